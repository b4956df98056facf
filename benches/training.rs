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
//! whole `fig7_complex_matrix` sweep at its defaults (45 runs).

use std::time::Instant;

use dialbits::communication::units::UnitKind;
use dialbits::experiments::registry::{self, Experiment};
use dialbits::experiments::sweep::SweepArgs;
use dialbits::flags::TrainArgs;
use dialbits::learning::config::TrainConfig;
use dialbits::learning::dial::{MatrixSetup, SwitchTrainer};
use dialbits::learning::dqn::Regime;
use dialbits::learning::task::TrainWindow;
use dialbits::sweeps::driver::run_sweep;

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
    match dialbits::networks::gemm::Isa::detect() {
        dialbits::networks::gemm::Isa::Avx512 => 64.0,
        dialbits::networks::gemm::Isa::Avx2 => 32.0,
        dialbits::networks::gemm::Isa::Portable => 4.0,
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
    let isa = format!("{:?}", dialbits::networks::gemm::Isa::detect());
    format!("{cpu}, {cores} cores, products on {isa}")
}

/// The core's peak as the speed table's header and the console state it.
fn peak_words() -> String {
    let per_cycle = peak_flop_per_cycle();
    match measured_ghz() {
        Some(ghz) => format!(
            "the core's f32 peak is {per_cycle:.0} FLOP per cycle with {:?} FMA, {:.0} GFLOP/s at the {ghz:.2} GHz a dependent-add chain measured",
            dialbits::networks::gemm::Isa::detect(),
            per_cycle * ghz
        ),
        None => format!("the core's f32 peak is {per_cycle:.0} FLOP per cycle, {:.0} GFLOP/s at 3 GHz", per_cycle * 3.0),
    }
}

/// Writes the speed table (every trainer line of this run) as the
/// `trainers` part of the Markdown file at `path` (its other parts, the
/// ratios to the peers, left as they are).
fn write_markdown(path: &str, started: &str) {
    let mut md = format!(
        "## Every trainer, one thread\n\nWritten by `cargo bench --profile dev --bench training -- --markdown {path}` on {started} (UTC), on {}. \
         Each speed is the median of five timed blocks (the fastest beside it): this virtual machine's speed drifts by up to 2x over minutes, and the last column is the core's clock measured around the blocks (a chain of dependent additions, one per cycle). \
         These absolute rates are for reading one trainer against another in the same run; against another implementation, the ratios above are the figures. \
         GFLOP/s counts the Complex Matrix step's dense products (6.51 MFLOP per iteration); {}.\n\n\
         | experiment | regime | unit | iterations/s | fastest block | GFLOP/s in products | metrics per evaluation | diagnostics per evaluation | clock (GHz) |\n|---|---|---|---|---|---|---|---|---|\n",
        machine(),
        peak_words()
    );
    for r in ROWS.lock().expect("one thread").iter() {
        md.push_str(r);
        md.push('\n');
    }
    write_section(path, "trainers", &md);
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
        let mut rng = dialbits::rng::rng_from_seed(2);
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
    use dialbits::networks::gemm::{matmul_with, Init, Isa};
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

/// The Complex Matrix step's products as they run inside the step against the
/// same products run alone, one unit: each product's shape and layout is
/// tallied over `iterations` steps, then run alone in a loop on operands of
/// its shape. Returns (in-step product time, alone product time, step time), seconds per iteration.
fn bench_products(unit: UnitKind, iterations: usize, print: bool) -> (f64, f64, f64) {
    use dialbits::networks::gemm::{tally, Isa};
    let e = Experiment::ComplexMatrix;
    let mut sweep = SweepArgs::defaults(&std::env::temp_dir());
    let fig = e.figure(e.task(), &mut sweep, &TrainArgs::default()).expect("valid");
    let mut t = fig.task.build(&fig.train, unit, 1).expect("valid setup");
    let mut window = TrainWindow::new(fig.ewma_alpha);
    for _ in 0..2_000 {
        t.train_iteration(&mut window).expect("trains");
    }
    tally::start();
    let t0 = Instant::now();
    for _ in 0..iterations {
        t.train_iteration(&mut window).expect("trains");
    }
    let step = t0.elapsed().as_secs_f64() / iterations as f64;
    let seen = tally::stop();
    let isa = Isa::detect();
    let (mut inside, mut alone) = (0.0, 0.0);
    if print {
        println!(
            "\n{} step's products, inside the step and alone (GFLOP/s, one thread, {iterations} steps):",
            unit.label()
        );
    }
    for (p, calls, took) in seen {
        let per_step = calls as f64 / iterations as f64;
        let in_step = took.as_secs_f64() / iterations as f64;
        let mut ops = p.operands();
        let reps = ((5e8 / p.flops()) as usize).max(100);
        for _ in 0..reps / 10 {
            p.run(isa, &mut ops);
        }
        let t0 = Instant::now();
        for _ in 0..reps {
            p.run(isa, &mut ops);
        }
        let one = t0.elapsed().as_secs_f64() / reps as f64;
        inside += in_step;
        alone += one * per_step;
        if print {
            println!(
                "  {:>3}x{:>3}x{:>3} {}{}{}{}  x{per_step:<4.0} inside {:>6.1}   alone {:>6.1}   ({:.1} us per step inside)",
                p.m,
                p.k,
                p.n,
                if p.a_transposed { "A^T " } else { "    " },
                if p.b_transposed { "B^T " } else { "    " },
                if p.accumulates { "+= " } else if p.biased { "+b " } else { "   " },
                if p.relu { "relu" } else { "    " },
                p.flops() * per_step / in_step / 1e9,
                p.flops() / one / 1e9,
                in_step * 1e6
            );
        }
    }
    if print {
        println!(
            "  products {:.1} us per step inside, {:.1} us alone: {:.0}% of the alone rate; the step takes {:.1} us ({:.0} it/s)",
            inside * 1e6,
            alone * 1e6,
            100.0 * alone / inside,
            step * 1e6,
            1.0 / step
        );
    }
    (inside, alone, step)
}

/// The Complex Matrix nets' parameter counts (C-Net, A-Net) at the defaults.
fn complex_matrix_params() -> (usize, usize) {
    use dialbits::networks::{InputSpec, Net, NetModel, NetSpec};
    let (cfg, setup) = (TrainConfig::default(), registry::COMPLEX_MATRIX);
    let mut rng = dialbits::rng::rng_from_seed(0);
    let mut count = |msg_in: usize, hidden: Vec<usize>, out: usize| {
        let spec = NetSpec {
            input: InputSpec::OneHot(setup.numbers),
            msg_in,
            hidden,
            out,
            dueling: 0,
            model: NetModel::Dial,
        };
        Net::new(spec, &mut rng).expect("valid").n_params()
    };
    (
        count(0, vec![cfg.c_hidden], setup.bits),
        count(setup.received_width(), vec![cfg.a_hidden, cfg.a_hidden], 2),
    )
}

/// Seconds of one Adam step over both Complex Matrix nets, run alone.
fn adam_alone() -> f64 {
    use dialbits::networks::{Optimizer, OptimizerKind};
    let (c, a) = complex_matrix_params();
    let mut nets: Vec<(Vec<f32>, Vec<f32>, Optimizer)> = [c, a]
        .into_iter()
        .map(|n| {
            let p: Vec<f32> = (0..n).map(|i| (i % 97) as f32 * 0.01 - 0.5).collect();
            let g: Vec<f32> = (0..n).map(|i| (i % 89) as f32 * 1e-3 - 0.04).collect();
            (p, g, Optimizer::new(OptimizerKind::Adam, 1e-3, n))
        })
        .collect();
    let reps = 5_000;
    let t0 = Instant::now();
    for _ in 0..reps {
        for (p, g, opt) in nets.iter_mut() {
            opt.step(p, g);
        }
    }
    t0.elapsed().as_secs_f64() / reps as f64
}

/// The step's efficiency, STE and DRU: its products inside the step against
/// the same products alone, and the whole step against the bound of its
/// products at their alone rate plus Adam alone. Returns the Markdown rows.
fn bench_efficiency(iterations: usize) -> Vec<String> {
    let mut rows = Vec::new();
    for unit in [UnitKind::Ste, UnitKind::Dru] {
        let (inside, alone, step) = bench_products(unit, iterations, true);
        let adam = adam_alone();
        let bound = alone + adam;
        println!(
            "  bound: products alone {:.1} us + Adam alone {:.1} us = {:.1} us ({:.0} it/s); the step is at {:.2} of it",
            alone * 1e6,
            adam * 1e6,
            bound * 1e6,
            1.0 / bound,
            bound / step
        );
        let flops = flops_per_iteration(&registry::COMPLEX_MATRIX, &TrainConfig::default());
        rows.push(format!(
            "| {} | {:.1} | {:.1} ({:.0} GFLOP/s) | {:.1} ({:.0} GFLOP/s) | **{:.0}%** | {:.1} | {:.1} | {:.1} | **{:.2}** |",
            unit.label(),
            step * 1e6,
            inside * 1e6,
            flops / inside / 1e9,
            alone * 1e6,
            flops / alone / 1e9,
            100.0 * alone / inside,
            adam * 1e6,
            bound * 1e6,
            (step - inside) * 1e6,
            bound / step
        ));
    }
    rows
}

/// Microseconds per call of the step's element-wise parts over the Complex
/// Matrix's 39,818 parameters (C-Net and A-Net together).
fn bench_parts() {
    use dialbits::networks::{clip_grad_norm, Optimizer, OptimizerKind};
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

/// A peer DIAL of the benchmark configuration, outside this repository: its
/// name, the Python that runs it and its script (named by an environment
/// variable, so no path of ours points outside the clone).
struct Peer {
    name: String,
    python: String,
    script: std::path::PathBuf,
}

impl Peer {
    /// `jax=PYTHON` or `torch=PYTHON`; the script from `DISCO_JAX_PEER` /
    /// `DISCO_TORCH_PEER`. A bad spec is an error that says what to give.
    fn parse(spec: &str) -> Result<Peer, String> {
        let (name, python) = spec
            .split_once('=')
            .ok_or_else(|| format!("--peer {spec}: give NAME=PYTHON, e.g. jax=jax-venv/bin/python"))?;
        let var = match name {
            "jax" => "DISCO_JAX_PEER",
            "torch" => "DISCO_TORCH_PEER",
            other => return Err(format!("--peer {other}=...: the peers are jax and torch")),
        };
        let script = std::env::var_os(var)
            .map(std::path::PathBuf::from)
            .ok_or_else(|| format!("--peer {name}=...: set {var} to the peer's script ({name}_dial_matrix.py)"))?;
        if !script.is_file() {
            return Err(format!("{var}={}: no such file", script.display()));
        }
        Ok(Peer {
            name: name.to_string(),
            python: python.to_string(),
            script,
        })
    }

    /// One run of `iterations` at `seed`, one thread: its iterations per second
    /// (the training loop alone, as the peer times it) and its final line.
    fn run(&self, unit: UnitKind, iterations: usize, seed: u64) -> Result<(f64, String), String> {
        let out = std::process::Command::new(&self.python)
            .arg(&self.script)
            .args(["--unit", unit.name(), "--threads", "1"])
            .args(["--iters", &iterations.to_string(), "--seed", &seed.to_string()])
            .env("OMP_NUM_THREADS", "1")
            .output()
            .map_err(|e| format!("running {} {}: {e}", self.python, self.script.display()))?;
        let text = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            return Err(format!(
                "{} peer failed ({}): {}{}",
                self.name,
                out.status,
                text,
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let line = text
            .lines()
            .find(|l| l.contains("it/s"))
            .ok_or_else(|| format!("no speed in the {} peer's output: {text}", self.name))?;
        let rate = line
            .split(" = ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| format!("cannot read the {} peer's speed from: {line}", self.name))?;
        Ok((rate, line.to_string()))
    }
}

/// Pins this thread (and so every process it starts) to one core.
fn pin_to_core(core: usize) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it;
    // sched_setaffinity reads it for this thread (pid 0).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(format!(
                "cannot pin to core {core}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// Our whole training loop of `iterations` from a fresh Complex Matrix
/// trainer at `seed` (what the peers time: their loop from iteration 0).
fn ours_complex_matrix(unit: UnitKind, iterations: usize, seed: u64) -> f64 {
    let e = Experiment::ComplexMatrix;
    let mut sweep = SweepArgs::defaults(&std::env::temp_dir());
    let fig = e.figure(e.task(), &mut sweep, &TrainArgs::default()).expect("valid");
    let mut t = fig.task.build(&fig.train, unit, seed).expect("valid setup");
    let mut window = TrainWindow::new(fig.ewma_alpha);
    let t0 = Instant::now();
    for _ in 0..iterations {
        t.train_iteration(&mut window).expect("trains");
    }
    iterations as f64 / t0.elapsed().as_secs_f64()
}

/// The median and the range of some values.
fn spread(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let mid = if s.len() % 2 == 1 {
        s[s.len() / 2]
    } else {
        (s[s.len() / 2 - 1] + s[s.len() / 2]) / 2.0
    };
    (mid, s[0], s[s.len() - 1])
}

/// Our Complex Matrix step beside each peer on one pinned core: for STE and
/// DRU, `pairs` pairs of runs of the same configuration and iteration count,
/// ours and the peer's in turn (which goes first alternates, so a drift of
/// the clock cancels), the clock measured around each run. Each pair gives
/// one ratio of iteration rates; the median and the range over pairs are the
/// figures. Returns the Markdown rows.
fn bench_ratios(peers: &[Peer], pairs: usize, iterations: usize, core: usize) -> Result<Vec<String>, String> {
    pin_to_core(core)?;
    println!("Speed ratios: Complex Matrix (N = 5, M = 256, 8 bits, hidden 64, batch 32), {iterations} iterations per run, one thread on core {core}, {pairs} pairs");
    let mut rows = Vec::new();
    for peer in peers {
        for unit in [UnitKind::Ste, UnitKind::Dru] {
            let (mut ours, mut theirs, mut ratios, mut clocks) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for pair in 0..pairs {
                let seed = pair as u64;
                let mut clocked = |f: &mut dyn FnMut() -> Result<f64, String>| -> Result<f64, String> {
                    let before = measured_ghz();
                    let r = f()?;
                    if let (Some(a), Some(b)) = (before, measured_ghz()) {
                        clocks.extend([a, b]);
                    }
                    Ok(r)
                };
                let mut run_ours = || Ok(ours_complex_matrix(unit, iterations, seed));
                let mut run_peer = || peer.run(unit, iterations, seed).map(|(r, _)| r);
                let (a, b) = if pair % 2 == 0 {
                    let a = clocked(&mut run_ours)?;
                    (a, clocked(&mut run_peer)?)
                } else {
                    let b = clocked(&mut run_peer)?;
                    (clocked(&mut run_ours)?, b)
                };
                println!(
                    "  {:<5} {:<4} pair {pair}: disco {a:>7.0} it/s   {} {b:>7.0} it/s   ratio {:.2}",
                    peer.name,
                    unit.label(),
                    peer.name,
                    a / b
                );
                ours.push(a);
                theirs.push(b);
                ratios.push(a / b);
            }
            let (r, r_lo, r_hi) = spread(&ratios);
            let (o, o_lo, o_hi) = spread(&ours);
            let (t, t_lo, t_hi) = spread(&theirs);
            let (_, g_lo, g_hi) = if clocks.is_empty() {
                (0.0, f64::NAN, f64::NAN)
            } else {
                spread(&clocks)
            };
            println!(
                "  {:<5} {:<4} ratio {r:.2} (range {r_lo:.2}-{r_hi:.2} over {pairs} pairs)",
                peer.name,
                unit.label()
            );
            rows.push(format!(
                "| {} | {} | **{r:.2}** | {r_lo:.2}-{r_hi:.2} | {o:.0} ({o_lo:.0}-{o_hi:.0}) | {t:.0} ({t_lo:.0}-{t_hi:.0}) | {g_lo:.2}-{g_hi:.2} |",
                peer.name,
                unit.label()
            ));
        }
    }
    Ok(rows)
}

/// Replaces the part of the Markdown file at `path` between
/// `<!-- NAME -->` and `<!-- end of NAME -->` with `body`, leaving the rest
/// as it was. A file without that part gets it at the end (a new file starts
/// with the page's title); the ratios go first, before the trainers' table.
fn write_section(path: &str, name: &str, body: &str) {
    let (open, close) = (format!("<!-- {name} -->"), format!("<!-- end of {name} -->"));
    let old = std::fs::read_to_string(path).unwrap_or_else(|_| "# Training speed\n".to_string());
    let section = format!("{open}\n{body}{close}");
    let new = match (old.find(&open), old.find(&close)) {
        (Some(a), Some(b)) if a < b => format!("{}{section}{}", &old[..a], &old[b + close.len()..]),
        _ => match old.find("<!-- trainers -->") {
            Some(at) if name == "ratios" => format!("{}{section}\n\n{}", &old[..at], &old[at..]),
            _ => format!("{}\n\n{section}\n", old.trim_end()),
        },
    };
    std::fs::write(path, new).unwrap_or_else(|e| panic!("writing {path}: {e}"));
    println!("\nwritten: {path} ({name})");
}

/// Every value of a repeatable flag (`--peer jax=... --peer torch=...`).
fn values_of<'a>(args: &'a [String], flag: &str) -> Vec<&'a str> {
    args.windows(2)
        .filter(|w| w[0] == flag)
        .map(|w| w[1].as_str())
        .collect()
}

/// A number flag's value, or its default; a bad value exits with a clear message.
fn number_of(args: &[String], flag: &str, default: usize) -> usize {
    match values_of(args, flag).last() {
        None => default,
        Some(v) => v.parse().unwrap_or_else(|_| {
            eprintln!("{flag} {v}: give a whole number");
            std::process::exit(2)
        }),
    }
}

/// `-- --peer jax=PY [--peer torch=PY] [--pairs 3] [--iters 20000] [--core N] [--markdown PATH]`:
/// the ratio table and the step's efficiency, written as the `ratios` part of PATH.
fn ratios(args: &[String]) {
    let peers: Vec<Peer> = values_of(args, "--peer")
        .into_iter()
        .map(Peer::parse)
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
    let pairs = number_of(args, "--pairs", 3);
    let iterations = number_of(args, "--iters", 20_000);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let core = number_of(args, "--core", cores - 1);
    if pairs == 0 || iterations == 0 || core >= cores {
        eprintln!("--pairs and --iters must be positive and --core below {cores}");
        std::process::exit(2);
    }
    let started = std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|_| "an unknown date".into());
    // Before pinning, which narrows what the process sees to one core.
    let machine = machine();
    let rows = bench_ratios(&peers, pairs, iterations, core).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    println!("\nThe step's efficiency (one thread, core {core}):");
    let efficiency = bench_efficiency(4_000);
    if let Some(path) = values_of(args, "--markdown").last() {
        let mut body = format!(
            "## Speed as ratios to peers measured beside us\n\n\
             Written by `cargo bench --profile dev --bench training -- {} --pairs {pairs} --iters {iterations} --markdown {path}` on {started} (UTC), on {}, every run pinned to core {core}. \
             Each pair runs our Complex Matrix training loop and the peer's (the same configuration: N = 5, M = 256, 8 bits, hidden 64, batch 32, Adam 1e-3; {iterations} iterations from a fresh start at the pair's seed; the peer's own timing of its loop, without its import and compilation) one after the other on that core, which goes first alternating; each pair gives one ratio of iteration rates. \
             The ratio is the figure; the rates beside it only say where it came from, and the clock column is the range measured around the runs (a chain of dependent additions, one per cycle).\n\n\
             | peer | unit | ratio (median) | ratio range | disco it/s (median, range) | peer it/s (median, range) | clock (GHz) |\n|---|---|---|---|---|---|---|\n",
            values_of(args, "--peer").iter().map(|p| format!("--peer {p}")).collect::<Vec<_>>().join(" "),
            machine,
        );
        for r in &rows {
            body.push_str(r);
            body.push('\n');
        }
        body.push_str(
            "\n### The step against its bound\n\n\
             The products' time inside the step is tallied per product (shape and layout) by the product kernels' own timer over 4,000 steps; each product is then run alone in a loop on operands of its shape, in the same run. \
             The bound is the step's products at their alone rate plus one Adam step over both nets' parameters alone (its square root and division are the step's other fixed cost): \
             `bound = sum over products of (calls per step x alone time) + Adam alone`. Everything else in the step (gathers, the unit, the TD targets, the embedding's scatter, zeroing, the clip) is the distance to the bound.\n\n\
             | unit | step (us) | products inside (us) | products alone (us) | inside at (of alone rate) | Adam alone (us) | bound (us) | step minus products (us) | step at (of bound) |\n|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &efficiency {
            body.push_str(r);
            body.push('\n');
        }
        write_section(path, "ratios", &body);
    }
}

fn main() {
    // As every binary: the sweeps train with these allocation settings.
    dialbits::cli::init();
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--peer") {
        ratios(&args);
        return;
    }
    if std::env::args().any(|a| a == "--products") {
        for unit in [UnitKind::Ste, UnitKind::Dru] {
            bench_products(unit, 4_000, true);
        }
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
        let done = run_sweep(&fig, &sweep).expect("fig7 runs");
        println!(
            "\nfig7_complex_matrix at its defaults ({} runs: every method at its seeds): {:.1} s wall",
            done.jobs.len(),
            t0.elapsed().as_secs_f64()
        );
    }
}
