//! A game of your own, end to end: a two-agent one-step game written here,
//! through the public `Task` and `Trainer` traits only, runs through a sweep
//! (parallel runs, recording, tables, pictures), resumes from disk, and gets
//! its rows in Table 4, with no change to the library.
//!
//! `cargo run --example coin_game -- /tmp/coin` trains STE and the
//! no-communication baseline for 3 seeds (a few seconds), writes
//! `/tmp/coin/data/coin_game.csv`, `/tmp/coin/figures/coin_game.png` and
//! `/tmp/coin/coin.rrd`, and prints the game's Table 4: STE learns the
//! one-bit code (a return near 1), the cut channel stays at a coin flip
//! (0.5). `tests/toy_task.rs` runs the same game and checks it.
//!
//! The game: the sender sees a coin b in {0, 1}; its one-bit message goes
//! through the discretization unit; the receiver, who sees nothing else,
//! must say b. Both get 1 for a right answer. The receiver's Q is linear in
//! the message, Q(a) = w_a m + c_a, learned by SGD on the squared error to
//! the reward, and the error's gradient reaches the sender's two logits
//! through the unit's backward, as in DIAL.

use std::path::Path;
use std::sync::Arc;

use dialbits::communication::metrics::CommMetrics;
use dialbits::communication::units::{DiscretizationUnit, UnitKind, UnitMode};
use dialbits::experiments::sweep::{Figure, SweepArgs};
use dialbits::learning::config::{Checked, TrainConfig};
use dialbits::learning::task::{Evaluation, Protocol, Task, TrainWindow, Trainer};
use dialbits::rng::{derive_seed, rng_from_seed, Rng};
use dialbits::sweeps::driver::run_sweep;
use dialbits::Result;
use ndarray::Array2;
use rand::Rng as _;

// ANCHOR: game
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoinGame {
    lr: f32,
}
// ANCHOR_END: game

// ANCHOR: state
struct CoinTrainer {
    cfg: Checked<TrainConfig>,
    unit: DiscretizationUnit,
    cut: bool,
    /// The sender's logit per coin value.
    logits: [f32; 2],
    /// The receiver's Q(a) = w[a] m + c[a].
    w: [f32; 2],
    c: [f32; 2],
    lr: f32,
    rng: Rng,
    iteration: usize,
}
// ANCHOR_END: state

impl CoinTrainer {
    fn greedy(&self, m: f32) -> usize {
        let q = [self.w[0] * m + self.c[0], self.w[1] * m + self.c[1]];
        usize::from(q[1] > q[0])
    }

    /// The message the receiver hears for coins `coins`, units in evaluation mode.
    fn heard(&self, coins: &[usize], rng: &mut Rng) -> Array2<f32> {
        self.heard_in(coins, rng, UnitMode::Eval)
    }

    /// The message the receiver hears for coins `coins`, units in `mode`.
    fn heard_in(&self, coins: &[usize], rng: &mut Rng, mode: UnitMode) -> Array2<f32> {
        let x = Array2::from_shape_fn((coins.len(), 1), |(r, _)| self.logits[coins[r]]);
        let m = self.unit.forward_mode(mode, x.view(), rng);
        if self.cut {
            Array2::zeros(m.raw_dim())
        } else {
            m
        }
    }
}

// ANCHOR: trainer
impl Trainer for CoinTrainer {
    fn train_iteration(&mut self, window: &mut TrainWindow) -> Result<()> {
        let b = self.cfg.batch;
        let coins: Vec<usize> = (0..b).map(|_| self.rng.random_range(0..2)).collect();
        let x = Array2::from_shape_fn((b, 1), |(r, _)| self.logits[coins[r]]);
        let (m, cache) = self.unit.forward_train(x.view(), &mut self.rng);
        let m = if self.cut { Array2::zeros(m.raw_dim()) } else { m };
        let eps = self.cfg.epsilon(self.iteration);
        let (mut loss, mut ret) = (0.0, 0.0);
        let mut dm = Array2::zeros((b, 1));
        let (mut gw, mut gc) = ([0.0f32; 2], [0.0f32; 2]);
        for r in 0..b {
            let mr = m[[r, 0]];
            let a = if self.rng.random::<f32>() < eps {
                self.rng.random_range(0..2)
            } else {
                self.greedy(mr)
            };
            let reward = f32::from(u8::from(a == coins[r]));
            let err = self.w[a] * mr + self.c[a] - reward;
            loss += f64::from(err * err);
            ret += f64::from(reward);
            let d = 2.0 * err / b as f32;
            gw[a] += d * mr;
            gc[a] += d;
            dm[[r, 0]] = if self.cut { 0.0 } else { d * self.w[a] };
        }
        let dx = self.unit.backward(&cache, dm.view());
        for r in 0..b {
            self.logits[coins[r]] -= self.lr * dx[[r, 0]];
        }
        for a in 0..2 {
            self.w[a] -= self.lr * gw[a];
            self.c[a] -= self.lr * gc[a];
        }
        let amp = x.iter().map(|v| f64::from(v.abs())).sum::<f64>() / b as f64;
        window.update(loss / b as f64, amp);
        window.training_return(ret / b as f64);
        self.iteration += 1;
        Ok(())
    }

    fn evaluate(&self, episodes: usize, rng: &mut Rng) -> Result<Evaluation> {
        let coins: Vec<usize> = (0..episodes).map(|_| rng.random_range(0..2)).collect();
        let m = self.heard(&coins, rng);
        let right = (0..episodes).filter(|&r| self.greedy(m[[r, 0]]) == coins[r]).count();
        Ok(Evaluation {
            mean_return: right as f64 / episodes as f64,
            amplitude: f64::from(self.logits[0].abs() + self.logits[1].abs()) / 2.0,
            messages: m.slice(ndarray::s![..episodes.min(4), ..]).mapv(|v| u8::from(v > 0.5)),
            scenes: Vec::new(),
        })
    }

    fn train_mode_return(&self, episodes: usize, rng: &mut Rng) -> Result<f64> {
        let coins: Vec<usize> = (0..episodes).map(|_| rng.random_range(0..2)).collect();
        let m = self.heard_in(&coins, rng, UnitMode::Train);
        let right = (0..episodes).filter(|&r| self.greedy(m[[r, 0]]) == coins[r]).count();
        Ok(right as f64 / episodes as f64)
    }

    fn comm_metrics(&self, rng: &mut Rng) -> Result<CommMetrics> {
        let m = self.heard(&[0, 1], rng);
        let mut joint = Array2::zeros((2, 2));
        for b in 0..2 {
            joint[[b, usize::from(m[[b, 0]] > 0.5)]] += 1;
        }
        let actions = vec![(0..2).map(|b| self.greedy(m[[b, 0]])).collect()];
        Ok(CommMetrics::from_counts_and_actions(&joint, &actions, 2))
    }

    fn protocol(&self, episodes: usize, rng: &mut Rng) -> Result<Protocol> {
        let coins: Vec<usize> = (0..episodes).map(|_| rng.random_range(0..2)).collect();
        let m = self.heard(&coins, rng);
        let mut sent = Array2::zeros((2, 2));
        for (r, &b) in coins.iter().enumerate() {
            sent[[b, usize::from(m[[r, 0]] > 0.5)]] += 1;
        }
        let right = (0..episodes).filter(|&r| self.greedy(m[[r, 0]]) == coins[r]).count();
        Ok(Protocol {
            mean_return: right as f64 / episodes as f64,
            received: sent.clone(),
            sent,
        })
    }

    fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::json!({ "logits": self.logits, "w": self.w, "c": self.c });
        dialbits::recording::tables::write_json(path, &json)
    }
}
// ANCHOR_END: trainer

// ANCHOR: task
impl Task for CoinGame {
    fn cost_per_iteration(&self, train: &TrainConfig) -> f64 {
        // Two scalar weights per episode of the batch.
        2.0 * train.batch as f64
    }

    fn describe(&self) -> String {
        format!("coin game (two agents, one bit), receiver lr {}", self.lr)
    }

    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "coin-game": self })
    }

    fn check(&self) -> Result<()> {
        if self.lr > 0.0 {
            Ok(())
        } else {
            Err(dialbits::DiscoError::invalid("lr", self.lr, "must be > 0"))
        }
    }

    fn protocol_axes(&self) -> [&'static str; 2] {
        ["coin", "message"]
    }

    fn noisy_channel(&self) -> bool {
        false
    }

    fn build(&self, train: &Checked<TrainConfig>, unit: UnitKind, seed: u64) -> Result<Box<dyn Trainer>> {
        let mut init = rng_from_seed(derive_seed(seed, &["init"]));
        Ok(Box::new(CoinTrainer {
            cfg: train.clone(),
            unit: unit.build(train.unit_params())?,
            cut: unit == UnitKind::NoComm,
            logits: [init.random_range(-0.1..0.1), init.random_range(-0.1..0.1)],
            w: [0.0; 2],
            c: [0.0; 2],
            lr: self.lr,
            rng: rng_from_seed(derive_seed(seed, &["train"])),
            iteration: 0,
        }))
    }

    fn load(&self, path: &Path) -> Result<Box<dyn Trainer>> {
        Err(dialbits::DiscoError::Malformed {
            path: path.to_path_buf(),
            why: "the coin game does not load runs".into(),
        })
    }
}
// ANCHOR_END: task

// ANCHOR: figure
/// The coin game as a figure: its task, budget and evaluation protocol.
pub fn coin_figure(iterations: usize) -> Figure {
    let train = TrainConfig {
        iterations,
        eval_every: 50,
        eval_episodes: 200,
        eps_decay: iterations / 2,
        ..TrainConfig::default()
    };
    Figure::new(
        "coin_game",
        "coin_game",
        ("The coin game", "(a toy task, not in the paper)"),
        Arc::new(CoinGame { lr: 0.5 }),
        train,
        500,
    )
    .unwrap()
}
// ANCHOR_END: figure

// ANCHOR: sweep
/// The sweep the example and its test run: STE and the no-communication
/// baseline, 3 seeds, 2 threads, a recording in `dir`.
pub fn coin_sweep(dir: &Path) -> SweepArgs {
    SweepArgs {
        units: vec![UnitKind::Ste, UnitKind::NoComm],
        seeds: 3,
        threads: 2,
        recording: Some(dir.join("coin.rrd")),
        no_recording: false,
        ..SweepArgs::defaults(dir)
    }
}
// ANCHOR_END: sweep

#[allow(dead_code)] // the test includes this file for its game, not its main
fn main() -> anyhow::Result<()> {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "/tmp/coin".into());
    let out = run_sweep(&coin_figure(600), &coin_sweep(Path::new(&dir)))?;
    let rows = dialbits::reports::analysis::table4(&[Path::new(&dir).join("data")])?;
    println!(
        "{} runs trained, {} found on disk",
        out.trained,
        out.jobs.len() - out.trained
    );
    println!("{}", dialbits::reports::analysis::table4_markdown(&rows));
    Ok(())
}
