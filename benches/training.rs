//! Training speed of the DIAL trainers, one thread, per experiment and unit.
//!
//! `cargo bench --bench training` prints training iterations per second for
//! every experiment of the registry and every unit, each trainer built and
//! driven through the trainer interface (`Task::build`, `Trainer::train_iteration`)
//! as the sweeps drive it, so a new task is benchmarked without a change here;
//! the FLOPs per iteration of the Complex Matrix's matrix products against the
//! core's peak; and the cost of the per-evaluation communication metrics, the
//! gradient diagnostics and the train-mode return's episodes as shares of
//! training at the figure's evaluation interval; then the same for `--regime rllib` beside the dial
//! regime's speed (the claims issue's target: no less than half of it on the
//! Complex Matrix at the same batch size); then the Switch Riddle's step in
//! episodes per second with the FLOPs of the days played against the core's
//! peak (`-- --switch` runs only that part; the Switch Riddle issue's target:
//! 1,500 episodes per second for n = 3). `cargo bench --bench training -- --fig7` also times the
//! whole `fig7_complex_matrix` sweep at its defaults (35 runs, about 8 minutes).

use std::time::Instant;

use disco::communication::units::UnitKind;
use disco::experiments::registry::{self, Experiment};
use disco::experiments::sweep::SweepArgs;
use disco::flags::TrainArgs;
use disco::learning::config::TrainConfig;
use disco::learning::dial::{MatrixSetup, SwitchTrainer};
use disco::learning::dqn::Regime;
use disco::learning::task::TrainWindow;
use disco::sweeps::driver::run_sweep;

/// Multiply-add FLOPs (2 per MAC) of one training iteration's dense products:
/// forward, the weight gradients and the input gradients. Gathers and element-wise
/// work are not counted.
fn flops_per_iteration(setup: &MatrixSetup, cfg: &TrainConfig) -> f64 {
    let rows = (cfg.batch * setup.agents) as f64;
    let (h, a, b) = (cfg.c_hidden as f64, cfg.a_hidden as f64, setup.bits as f64);
    let recv = setup.received_width() as f64;
    // C-Net: h -> bits (forward, dW; no dx needed below the gather but computed once: dx of h).
    let c = rows * h * b * 2.0 * 3.0;
    // A-Net: recv -> a (fwd, dW, dmsg), a -> a (fwd, dW, dx), a -> 2 (fwd, dW, dx).
    let an = rows * (recv * a + a * a + a * 2.0) * 2.0 * 3.0;
    c + an
}

/// One core's f32 FLOPs per cycle on the instruction set the products run
/// with: two FMA units of 16 lanes (AVX-512) or 8 lanes (AVX2), 2 FLOP each.
fn peak_flop_per_cycle() -> f64 {
    match disco::networks::gemm::Isa::detect() {
        disco::networks::gemm::Isa::Avx512 => 64.0,
        disco::networks::gemm::Isa::Avx2 => 32.0,
        disco::networks::gemm::Isa::Portable => 4.0,
    }
}

/// This core's clock in GHz, measured: a chain of dependent integer additions
/// retires one per cycle on every x86-64 core, so additions per second are
/// cycles per second (turbo included, which /proc/cpuinfo's MHz is not). The
/// fastest of five 20 ms samples. `None` off x86-64.
fn measured_ghz() -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    {
        let sample = || {
            let rounds: u64 = 200_000;
            let t0 = Instant::now();
            let mut x: u64 = 0;
            for _ in 0..rounds {
                // SAFETY: 100 register additions, no memory, no flags read.
                unsafe {
                    std::arch::asm!(
                        ".rept 100", "add {x}, 1", ".endr",
                        x = inout(reg) x,
                        options(nomem, nostack, pure)
                    );
                }
            }
            std::hint::black_box(x);
            (rounds * 100) as f64 / t0.elapsed().as_secs_f64() / 1e9
        };
        Some((0..5).map(|_| sample()).fold(0.0, f64::max))
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
}

/// One core's f32 peak in GFLOP/s at the measured clock (3 GHz if none was measured).
fn peak_gflops() -> f64 {
    peak_flop_per_cycle() * measured_ghz().unwrap_or(3.0)
}

/// Markdown rows of every trainer speed printed, for `-- --markdown PATH`.
static ROWS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

fn markdown_row(cells: &[String]) {
    ROWS.lock()
        .expect("one thread")
        .push(format!("| {} |", cells.join(" | ")));
}

/// The machine, for the speed table's header: CPU model, cores, compiler.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let isa = format!("{:?}", disco::networks::gemm::Isa::detect());
    format!("{cpu}, {cores} cores, products on {isa}")
}

/// The core's peak as the speed table's header and the console state it.
fn peak_words() -> String {
    let per_cycle = peak_flop_per_cycle();
    match measured_ghz() {
        Some(ghz) => format!(
            "the core's f32 peak is {per_cycle:.0} FLOP per cycle with {:?} FMA, {:.0} GFLOP/s at the {ghz:.2} GHz a dependent-add chain measured",
            disco::networks::gemm::Isa::detect(),
            per_cycle * ghz
        ),
        None => format!("the core's f32 peak is {per_cycle:.0} FLOP per cycle, {:.0} GFLOP/s at 3 GHz", per_cycle * 3.0),
    }
}

/// Writes the speed table (every trainer line of this run) to `path`.
fn write_markdown(path: &str, started: &str) {
    let mut md = format!(
        "# Training speed, one thread\n\nWritten by `cargo bench --profile dev --bench training -- --markdown {path}` on {started} (UTC), on {}. \
         Each speed is the median of five timed blocks (the fastest beside it): this virtual machine's speed drifts by up to 2x over minutes, and the last column is the core's clock measured around the blocks (a chain of dependent additions, one per cycle). \
         GFLOP/s counts the Complex Matrix step's dense products (6.51 MFLOP per iteration); {}.\n\n\
         | experiment | regime | unit | iterations/s | fastest block | GFLOP/s in products | metrics per evaluation | diagnostics per evaluation | clock (GHz) |\n|---|---|---|---|---|---|---|---|---|\n",
        machine(),
        peak_words()
    );
    for r in ROWS.lock().expect("one thread").iter() {
        md.push_str(r);
        md.push('\n');
    }
    std::fs::write(path, md).unwrap_or_else(|e| panic!("writing {path}: {e}"));
    println!("\nwritten: {path}");
}

/// Timed blocks per unit; the median block's speed is reported.
const BLOCKS: usize = 5;

/// Iterations timed per experiment (a few seconds each on one core).
fn timed_iterations(e: Experiment) -> usize {
    match e {
        Experiment::SimpleMatrix => 40_000,
        Experiment::SpeakerListener => 30_000,
        Experiment::SwitchRiddle => 100,
        Experiment::SwitchRiddle4 => 20,
        _ => 10_000,
    }
}

/// Iterations trained before the timing: past the start of learning (replay)
/// and the first allocations; the Switch Riddle's iterations are 32 whole
/// episodes each, so fewer.
fn warmup_iterations(e: Experiment, cfg: &TrainConfig) -> usize {
    match e {
        Experiment::SwitchRiddle | Experiment::SwitchRiddle4 => 20,
        _ => cfg.learning_starts / cfg.timesteps_per_iteration.min(cfg.rollout_fragment) + 200,
    }
}

/// Iterations per second of every unit on `e` in `regime`, printed and returned.
fn bench(e: Experiment, regime: Regime, dueling: Option<usize>, dial: Option<&[f64]>) -> Vec<f64> {
    let mut sweep = SweepArgs::defaults(&std::env::temp_dir());
    let flags = TrainArgs {
        regime: Some(regime),
        dueling,
        ..Default::default()
    };
    let fig = match e.figure(e.task(), &mut sweep, &flags) {
        Ok(fig) => fig,
        Err(why) => {
            println!("{:<16} {:<5} refused: {why}", e.entry().name, regime.name());
            return Vec::new();
        }
    };
    let mut speeds = Vec::new();
    let cfg = &fig.train;
    let complex_flops = flops_per_iteration(&registry::COMPLEX_MATRIX, cfg);
    let peak = peak_gflops();
    let iterations = timed_iterations(e);
    let args: Vec<String> = std::env::args().collect();
    let only_unit = args.iter().position(|a| a == "--unit").and_then(|i| args.get(i + 1));
    for unit in UnitKind::ALL {
        if only_unit.is_some_and(|u| u != unit.name()) {
            continue;
        }
        let mut t = fig.task.build(cfg, unit, 1).expect("valid setup");
        let mut window = TrainWindow::new(fig.ewma_alpha);
        for _ in 0..warmup_iterations(e, cfg) {
            t.train_iteration(&mut window).expect("trains");
        }
        // Five timed blocks: this virtual machine's speed drifts by 20% over
        // seconds, so the median block is reported, with the fastest beside it.
        let ghz_before = measured_ghz();
        let block = iterations / BLOCKS;
        let mut rates: Vec<f64> = (0..BLOCKS)
            .map(|_| {
                let t0 = Instant::now();
                for _ in 0..block {
                    t.train_iteration(&mut window).expect("trains");
                }
                block as f64 / t0.elapsed().as_secs_f64()
            })
            .collect();
        // The clock around the timed blocks: this VM's cores run between
        // about 2.7 and 3.5 GHz from one minute to the next.
        let ghz = ghz_before.zip(measured_ghz()).map(|(a, b)| (a + b) / 2.0);
        let clock = ghz.map_or(String::new(), |g| format!("{g:.2}"));
        rates.sort_by(f64::total_cmp);
        let (ips, best) = (rates[BLOCKS / 2], rates[BLOCKS - 1]);
        // The communication metrics run once per evaluation (every eval_every iterations).
        let mut rng = disco::rng::rng_from_seed(2);
        let reps = 20;
        let t1 = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(t.comm_metrics(&mut rng).expect("measures"));
        }
        let metric_s = t1.elapsed().as_secs_f64() / reps as f64;
        let overhead = 100.0 * metric_s / (cfg.eval_every as f64 / ips);
        // The mechanism columns (issue 15), also once per evaluation: the
        // gradient diagnostics and the train-mode return's episodes.
        let t2 = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(t.gradient_diagnostics(&mut rng).expect("measures"));
        }
        let grad_s = t2.elapsed().as_secs_f64() / reps as f64;
        let t3 = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(t.train_mode_return(cfg.eval_episodes, &mut rng).expect("plays"));
        }
        let gap_s = t3.elapsed().as_secs_f64() / reps as f64;
        let share = |s: f64| 100.0 * s / (cfg.eval_every as f64 / ips);
        let mechanism = format!(
            "gradients {:.2} ms ({:.1}%), train mode {:.2} ms ({:.1}%)",
            grad_s * 1e3,
            share(grad_s),
            gap_s * 1e3,
            share(gap_s)
        );
        let products = match (e == Experiment::ComplexMatrix, dial) {
            (true, None) => format!(
                "   {:>6.2} GFLOP/s in products ({:.0}% of peak)",
                complex_flops * ips / 1e9,
                100.0 * complex_flops * ips / 1e9 / peak
            ),
            (_, Some(d)) if !d.is_empty() => format!("   {:>5.2} x the dial regime", ips / d[speeds.len()]),
            _ => String::new(),
        };
        println!(
            "{:<16} {:<5} {:<10} {ips:>9.0} it/s (best {best:>6.0}) at {clock} GHz{products}   metrics {:>6.2} ms per evaluation = {overhead:.1}% of training; {mechanism}",
            e.entry().name,
            regime.name(),
            unit.label(),
            metric_s * 1e3
        );
        markdown_row(&[
            e.entry().name.to_string(),
            if dueling == Some(0) {
                format!("{} --dueling 0", regime.name())
            } else {
                regime.name().to_string()
            },
            unit.label().to_string(),
            format!("{ips:.0}"),
            format!("{best:.0}"),
            if e == Experiment::ComplexMatrix && dial.is_none() {
                format!(
                    "{:.1} ({:.0}% of peak)",
                    complex_flops * ips / 1e9,
                    100.0 * complex_flops * ips / 1e9 / peak
                )
            } else {
                String::new()
            },
            format!("{:.2} ms ({overhead:.1}% of training)", metric_s * 1e3),
            mechanism,
            clock,
        ]);
        speeds.push(ips);
    }
    speeds
}

/// The Switch Riddle's training step at DIAL's sizes (batch 32, hidden
/// 128, two GRU layers), one thread: episodes per second, and the FLOPs of
/// the days actually played (a batch stops once all its episodes ended)
/// against the core's peak. Trained past the start first, so episodes last
/// as a learning team's do.
fn bench_switch(e: Experiment, warmup: usize, timed: usize) {
    let mut sweep = SweepArgs::defaults(&std::env::temp_dir());
    let fig = e.figure(e.task(), &mut sweep, &TrainArgs::default()).expect("valid");
    let setup = match e {
        Experiment::SwitchRiddle4 => registry::SWITCH_RIDDLE_4,
        _ => registry::SWITCH_RIDDLE_3,
    };
    for unit in [UnitKind::Dru, UnitKind::StGs] {
        let mut t = SwitchTrainer::new(setup.clone(), fig.train.clone(), unit, 1).expect("valid");
        for _ in 0..warmup {
            t.train_step().expect("trains");
        }
        let days0 = t.days_played();
        let t0 = Instant::now();
        for _ in 0..timed {
            t.train_step().expect("trains");
        }
        let s = t0.elapsed().as_secs_f64();
        let days = (t.days_played() - days0) as f64;
        let episodes = (timed * fig.train.batch) as f64 / s;
        let gflops = days * t.flops_per_day() / s / 1e9;
        let per_episode = t.flops_per_day() * setup.days() as f64 / fig.train.batch as f64 / 1e6;
        println!(
            "{:<16} {:<7} {episodes:>7.0} episodes/s ({:.1} it/s)   {:.1} days per batch   {gflops:>5.1} GFLOP/s = {:.0}% of the peak   ({per_episode:.1} MFLOP per full-length episode)",
            e.entry().name,
            unit.label(),
            timed as f64 / s,
            days / timed as f64,
            gflops / peak_gflops() * 100.0
        );
        markdown_row(&[
            e.entry().name.to_string(),
            "dial".into(),
            unit.label().to_string(),
            format!("{:.1}", timed as f64 / s),
            String::new(),
            format!("{gflops:.1} (the GRU net's products; {episodes:.0} episodes/s)"),
            String::new(),
            String::new(),
            measured_ghz().map_or(String::new(), |g| format!("{g:.2}")),
        ]);
    }
}

/// GFLOP/s of the suite's product kernels against ndarray's (`matrixmultiply`)
/// on the Complex Matrix step's shapes, each instruction set this CPU has.
fn bench_kernels() {
    use disco::networks::gemm::{matmul_with, Init, Isa};
    use ndarray::{linalg::general_mat_mul, Array2};
    println!("\nProduct kernels on the Complex Matrix step's shapes (m x k times k x n; GFLOP/s, one thread):");
    let shapes = [
        ("A-Net hidden forward", 160, 64, 64, false, false),
        ("A-Net message forward", 160, 32, 64, false, false),
        ("A-Net hidden dW = X^T dY", 64, 160, 64, true, false),
        ("A-Net hidden dX = dY W^T", 160, 64, 64, false, true),
        ("C-Net output forward", 160, 64, 8, false, false),
        ("GRU input map (Switch)", 96, 128, 384, false, false),
    ];
    for (what, m, k, n, ta, tb) in shapes {
        let a_store = if ta {
            Array2::from_elem((k, m), 0.5f32)
        } else {
            Array2::from_elem((m, k), 0.5f32)
        };
        let b_store = if tb {
            Array2::from_elem((n, k), 0.25f32)
        } else {
            Array2::from_elem((k, n), 0.25f32)
        };
        let a = if ta { a_store.t() } else { a_store.view() };
        let b = if tb { b_store.t() } else { b_store.view() };
        let mut c = Array2::zeros((m, n));
        let flops = 2.0 * (m * k * n) as f64;
        let reps = (2e9 / flops) as usize;
        let time = |f: &mut dyn FnMut()| {
            for _ in 0..reps / 10 {
                f();
            }
            let t0 = Instant::now();
            for _ in 0..reps {
                f();
            }
            flops * reps as f64 / t0.elapsed().as_secs_f64() / 1e9
        };
        let mut line = format!("  {what:<26} {m:>3}x{k:>3}x{n:>3}");
        line += &format!(
            "   matrixmultiply {:>6.1}",
            time(&mut || general_mat_mul(1.0, &a, &b, 0.0, &mut c))
        );
        for isa in Isa::available() {
            let g = time(&mut || matmul_with(isa, a, b, &mut c.view_mut(), Init::Zero, false));
            line += &format!("   {isa:?} {g:>6.1}");
        }
        println!("{line}");
    }
}

/// Microseconds per call of the step's element-wise parts over the Complex
/// Matrix's 39,818 parameters (C-Net and A-Net together).
fn bench_parts() {
    use disco::networks::{clip_grad_norm, Optimizer, OptimizerKind};
    let n = 39_818;
    let mut p: Vec<f32> = (0..n).map(|i| (i % 97) as f32 * 0.01 - 0.5).collect();
    let g: Vec<f32> = (0..n).map(|i| (i % 89) as f32 * 1e-3 - 0.04).collect();
    let mut opt = Optimizer::new(OptimizerKind::Adam, 1e-3, n);
    let reps = 20_000;
    let time = |f: &mut dyn FnMut()| {
        let t0 = Instant::now();
        for _ in 0..reps {
            f();
        }
        t0.elapsed().as_secs_f64() / reps as f64 * 1e6
    };
    let adam = time(&mut || opt.step(&mut p, &g));
    let mut gc = g.clone();
    let clip = time(&mut || {
        std::hint::black_box(clip_grad_norm(&mut gc, 1e9));
    });
    let zero = time(&mut || gc.iter_mut().for_each(|v| *v = 0.0));
    println!("\nElement-wise parts over {n} parameters: Adam step {adam:.2} us, norm clip {clip:.2} us, zeroing {zero:.2} us");
}

/// Our Complex Matrix step beside the independent PyTorch DIAL of the same
/// configuration (a script outside this repository, named by the environment
/// variable `DISCO_TORCH_PEER`), both on one thread, one after the other:
/// `-- --peer PYTHON` with the Python that has torch.
fn bench_peer(python: &str) {
    let e = Experiment::ComplexMatrix;
    let mut sweep = SweepArgs::defaults(&std::env::temp_dir());
    let fig = e.figure(e.task(), &mut sweep, &TrainArgs::default()).expect("valid");
    let mut t = fig.task.build(&fig.train, UnitKind::Ste, 1).expect("valid setup");
    let mut window = TrainWindow::new(fig.ewma_alpha);
    for _ in 0..2_000 {
        t.train_iteration(&mut window).expect("trains");
    }
    let iterations = 20_000;
    // Ours is timed before and after the peer's run (this VM's speed drifts
    // over the minute the peer takes), with the clock measured beside each.
    let mut time_ours = || {
        let ghz = measured_ghz();
        let t0 = Instant::now();
        for _ in 0..iterations {
            t.train_iteration(&mut window).expect("trains");
        }
        (iterations as f64 / t0.elapsed().as_secs_f64(), ghz)
    };
    let before = time_ours();
    let Some(script) = std::env::var_os("DISCO_TORCH_PEER").map(std::path::PathBuf::from) else {
        eprintln!("--peer: set DISCO_TORCH_PEER to the PyTorch peer's script (torch_dial_matrix.py)");
        std::process::exit(2);
    };
    let out = std::process::Command::new(python)
        .arg(&script)
        .args(["--unit", "ste", "--iters", "20000", "--threads", "1"])
        .env("OMP_NUM_THREADS", "1")
        .output()
        .unwrap_or_else(|e| panic!("running {python} {}: {e}", script.display()));
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("it/s"))
        .unwrap_or_else(|| panic!("no speed in the peer's output: {text}"));
    let theirs: f64 = line
        .split(" = ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("cannot read the peer's speed from: {line}"));
    let peer_ghz = measured_ghz();
    let after = time_ours();
    let ours = (before.0 + after.0) / 2.0;
    let clock = |g: Option<f64>| g.map_or(String::new(), |g| format!(" at {g:.2} GHz"));
    println!("\nComplex Matrix, STE, one thread, 20k iterations each:");
    println!(
        "  disco   {ours:>8.0} it/s   (the mean of {:.0}{} before and {:.0}{} after the peer)",
        before.0,
        clock(before.1),
        after.0,
        clock(after.1)
    );
    println!("  PyTorch {theirs:>8.0} it/s   ({line}){}", clock(peer_ghz));
    println!("  ratio   {:>8.1} x", ours / theirs);
}

fn main() {
    // As every binary: the sweeps train with these allocation settings.
    disco::cli::init();
    let args: Vec<String> = std::env::args().collect();
    if let Some(python) = args.iter().position(|a| a == "--peer").and_then(|i| args.get(i + 1)) {
        bench_peer(python);
        return;
    }
    if std::env::args().any(|a| a == "--kernels") {
        bench_kernels();
        bench_parts();
        return;
    }
    let markdown = args
        .iter()
        .position(|a| a == "--markdown")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let started = std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|_| "an unknown date".into());
    trainers(&args);
    if let Some(path) = markdown {
        write_markdown(&path, &started);
    }
}

/// Every trainer's step (dial, rllib, the Switch Riddle; `--only NAME`,
/// `--unit NAME`, `--dial` and `--switch` select), then `--fig7`'s sweep.
fn trainers(args: &[String]) {
    let fig7 = args.iter().any(|a| a == "--fig7");
    let switch = || {
        println!("\nSwitch Riddle step (32 episodes x n agents per day, hidden 128, two GRU layers; FLOPs of the days played):");
        bench_switch(Experiment::SwitchRiddle, 300, 200);
        bench_switch(Experiment::SwitchRiddle4, 100, 40);
    };
    if args.iter().any(|a| a == "--switch") {
        switch();
        return;
    }
    let cfg = TrainConfig::default();
    let complex = registry::COMPLEX_MATRIX;
    let f = flops_per_iteration(&complex, &cfg);
    println!(
        "Complex Matrix step (batch {} episodes x {} agents, C-Net 256->{}->8, A-Net 256+{}->{}->{}->2):",
        cfg.batch,
        complex.agents,
        cfg.c_hidden,
        complex.received_width(),
        cfg.a_hidden,
        cfg.a_hidden
    );
    println!("  {:.2} MFLOP per iteration in dense products", f / 1e6);
    println!("  {}\n", peak_words());
    let mut dial = Vec::new();
    let only = args.iter().position(|a| a == "--only").and_then(|i| args.get(i + 1));
    for e in Experiment::ALL {
        if only.is_some_and(|name| name != e.entry().name) {
            dial.push(Vec::new());
            continue;
        }
        dial.push(bench(e, Regime::Dial, None, None));
    }
    if args.iter().any(|a| a == "--dial") || only.is_some() {
        return;
    }
    println!(
        "\n--regime rllib (an iteration: {} timesteps, one update of {} replayed transitions, dueling head 256):",
        4, cfg.batch
    );
    for (e, d) in Experiment::ALL.into_iter().zip(&dial) {
        bench(e, Regime::Rllib, None, Some(d));
    }
    switch();
    // The dueling head is most of the rllib regime's work (the Complex Matrix
    // A-Net's products grow about 6x); without it, the replay machinery's cost.
    println!("\n--regime rllib --dueling 0 (the same without the dueling head):");
    let complex = Experiment::ALL
        .iter()
        .position(|&e| e == Experiment::ComplexMatrix)
        .expect("registered");
    bench(Experiment::ComplexMatrix, Regime::Rllib, Some(0), Some(&dial[complex]));
    if fig7 {
        let dir = std::env::temp_dir().join("disco-bench-fig7");
        let mut sweep = SweepArgs {
            recording: Some(dir.join("fig7.rrd")),
            no_recording: false,
            overwrite: true,
            ..SweepArgs::defaults(&dir)
        };
        let e = Experiment::ComplexMatrix;
        let fig = e.figure(e.task(), &mut sweep, &Default::default()).expect("valid");
        let t0 = Instant::now();
        run_sweep(&fig, &sweep).expect("fig7 runs");
        println!(
            "\nfig7_complex_matrix at its defaults (35 runs: five units and two baselines): {:.1} s wall",
            t0.elapsed().as_secs_f64()
        );
    }
}
