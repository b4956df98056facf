//! Training speed of the DIAL trainer, one thread, per experiment and unit.
//!
//! `cargo bench --bench training` prints training iterations per second for the
//! Simple and Complex Matrix, the error-correction game and the speaker-listener
//! scenario for every unit, and
//! the FLOPs per iteration of the Complex Matrix's matrix products against the
//! core's peak, and the cost of the per-evaluation communication metrics as a
//! share of training. `cargo bench --bench training -- --fig7` also times the
//! whole `fig7_complex_matrix` sweep at its defaults (35 runs, about 8 minutes).

use std::time::Instant;

use disco::config::TrainConfig;
use disco::dial::{MatrixSetup, MatrixTrainer, SlTrainer};
use disco::discretize::UnitKind;
use disco::experiment::{run_sweep, Figure, SweepArgs, Task};
use disco::presets::{MatrixPreset, SlPreset};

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

fn bench(name: &str, setup: &MatrixSetup, iterations: usize) {
    let cfg = TrainConfig::default();
    for unit in UnitKind::ALL {
        let mut t = MatrixTrainer::new(setup.clone(), cfg.clone(), unit, 1).expect("valid setup");
        for _ in 0..200 {
            t.train_iteration();
        }
        let t0 = Instant::now();
        for _ in 0..iterations {
            t.train_iteration();
        }
        let dt = t0.elapsed().as_secs_f64();
        let ips = iterations as f64 / dt;
        let gflops = flops_per_iteration(setup, &cfg) * ips / 1e9;
        // The communication metrics run once per evaluation (every eval_every iterations).
        let mut rng = disco::rng::rng_from_seed(2);
        let reps = 20;
        let t1 = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(t.comm_metrics(&mut rng));
        }
        let metric_s = t1.elapsed().as_secs_f64() / reps as f64;
        let overhead = 100.0 * metric_s / (cfg.eval_every as f64 / ips);
        println!(
            "{name:<16} {:<10} {ips:>9.0} it/s   {gflops:>6.2} GFLOP/s in products   metrics {:>6.2} ms per evaluation = {overhead:.1}% of training",
            unit.label(),
            metric_s * 1e3
        );
    }
}

/// Speaker-listener iterations (one environment step + one replayed update) per second.
fn bench_speaker_listener(iterations: usize) {
    let cfg = TrainConfig::default();
    for unit in UnitKind::ALL {
        let mut t = SlTrainer::new(SlPreset::speaker_listener().setup, cfg.clone(), unit, 1).expect("valid setup");
        for _ in 0..cfg.learning_starts + 200 {
            t.train_iteration().expect("steps");
        }
        let t0 = Instant::now();
        for _ in 0..iterations {
            t.train_iteration().expect("steps");
        }
        let ips = iterations as f64 / t0.elapsed().as_secs_f64();
        let mut rng = disco::rng::rng_from_seed(2);
        let t1 = Instant::now();
        for _ in 0..20 {
            std::hint::black_box(t.comm_metrics(&mut rng).expect("steps"));
        }
        let metric_s = t1.elapsed().as_secs_f64() / 20.0;
        let every = SlPreset::speaker_listener().eval_every as f64;
        println!(
            "{:<16} {:<10} {ips:>9.0} it/s   metrics {:>6.2} ms per evaluation = {:.1}% of training",
            "speaker_listener",
            unit.label(),
            metric_s * 1e3,
            100.0 * metric_s / (every / ips)
        );
    }
}

fn main() {
    let fig7 = std::env::args().any(|a| a == "--fig7");
    let cfg = TrainConfig::default();
    let complex = MatrixPreset::complex_matrix().setup;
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
    println!("  one core's f32 peak with AVX2 FMA: 32 FLOP/cycle (about 96 GFLOP/s at 3 GHz)\n");
    bench("simple_matrix", &MatrixPreset::simple_matrix().setup, 20_000);
    bench("complex_matrix", &complex, 5_000);
    bench("error_correction", &MatrixPreset::error_correction().setup, 5_000);
    bench_speaker_listener(10_000);
    if fig7 {
        let p = MatrixPreset::complex_matrix();
        let fig = Figure {
            binary: p.binary,
            experiment: p.experiment,
            title: "bench",
            paper_words: "",
            task: Task::Matrix(p.setup),
            train: TrainConfig {
                iterations: p.iterations,
                ..TrainConfig::default()
            },
            ewma_alpha: 5e-5,
            protocol_episodes: 2_000,
        };
        let dir = std::env::temp_dir().join("disco-bench-fig7");
        let sweep = SweepArgs {
            units: UnitKind::ALL.to_vec(),
            seeds: 5,
            base_seed: 0,
            threads: 0,
            recording: Some(dir.join("fig7.rrd")),
            out_dir: dir.clone(),
            quick: false,
            no_recording: false,
            shard: disco::results::Shard::WHOLE,
            overwrite: true,
        };
        let t0 = Instant::now();
        run_sweep(&fig, &sweep).expect("fig7 runs");
        println!(
            "\nfig7_complex_matrix at its defaults (35 runs: five units and two baselines): {:.1} s wall",
            t0.elapsed().as_secs_f64()
        );
    }
}
