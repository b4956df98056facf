//! Every hyperparameter of the suite, in one place, with its default and its flag.
//!
//! The paper gives no hyperparameters (its authors ran RLlib's DQN and published
//! no code), so **every default below is ours**; the README lists them. They are
//! identical for all five units, as in the paper (section 5).
//!
//! A figure binary starts from [`TrainConfig::default`], applies its own budget
//! (iterations) and then the user's flags ([`TrainArgs`]), and calls
//! [`TrainConfig::check`] before anything runs. The resolved config is written
//! next to the results and logged to the recording.

use serde::{Deserialize, Serialize};

use crate::discretize::UnitParams;
use crate::error::{DiscoError, Result};
use crate::nn::OptimizerKind;

/// The DIAL trainer's hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Training iterations; one iteration is one batch of episodes and one gradient step.
    pub iterations: usize,
    /// Episodes per training batch (DIAL: 32 parallel episodes).
    pub batch: usize,
    /// Optimizer for both networks.
    pub optimizer: OptimizerKind,
    /// Learning rate.
    pub lr: f32,
    /// Global gradient-norm clip, per network (0 disables).
    pub grad_clip: f32,
    /// Hidden width of the C-Net (one hidden layer).
    pub c_hidden: usize,
    /// Hidden width of the A-Net (two hidden layers).
    pub a_hidden: usize,
    /// Epsilon-greedy exploration at iteration 0.
    pub eps_start: f32,
    /// Epsilon after the decay.
    pub eps_end: f32,
    /// Iterations over which epsilon decays linearly from start to end.
    pub eps_decay: usize,
    /// Noise and temperature of the discretization units.
    pub unit: UnitParams,
    /// Evaluate every this many iterations.
    pub eval_every: usize,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// Discount factor (multi-step environments).
    pub gamma: f32,
    /// Soft target-update weight (multi-step environments; paper Eq. 3).
    pub target_tau: f32,
    /// Replay buffer capacity in transitions (multi-step environments).
    pub replay: usize,
    /// Transitions collected before the first update (multi-step environments).
    pub learning_starts: usize,
    /// Communication metrics at each evaluation: messages drawn per sender
    /// observation (every observation value is enumerated) for H(m) and I(obs; m).
    pub metric_draws: usize,
    /// Communication metrics at each evaluation: receiver contexts (evaluation
    /// episodes) over which the causal influence of a message is averaged.
    pub metric_contexts: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            iterations: 100_000,
            batch: 32,
            optimizer: OptimizerKind::Adam,
            lr: 1e-3,
            grad_clip: 10.0,
            c_hidden: 64,
            a_hidden: 64,
            eps_start: 1.0,
            eps_end: 0.05,
            eps_decay: 5_000,
            unit: UnitParams::default(),
            eval_every: 100,
            eval_episodes: 100,
            gamma: 0.95,
            target_tau: 0.01,
            replay: 50_000,
            learning_starts: 1_000,
            metric_draws: 4,
            metric_contexts: 8,
        }
    }
}

fn positive(name: &'static str, v: usize) -> Result<()> {
    if v == 0 {
        return Err(DiscoError::invalid(name, v, "must be at least 1"));
    }
    Ok(())
}

fn probability(name: &'static str, v: f32) -> Result<()> {
    if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
        return Err(DiscoError::invalid(name, v, "must lie in [0, 1]"));
    }
    Ok(())
}

impl TrainConfig {
    /// Turns every out-of-range value into a clear error naming it.
    pub fn check(&self) -> Result<()> {
        positive("iterations", self.iterations)?;
        positive("batch", self.batch)?;
        positive("c-hidden", self.c_hidden)?;
        positive("a-hidden", self.a_hidden)?;
        positive("eval-every", self.eval_every)?;
        positive("eval-episodes", self.eval_episodes)?;
        positive("metric-draws", self.metric_draws)?;
        positive("metric-contexts", self.metric_contexts)?;
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(DiscoError::invalid(
                "lr",
                self.lr,
                "the learning rate must be a finite number > 0",
            ));
        }
        if !(self.grad_clip.is_finite() && self.grad_clip >= 0.0) {
            return Err(DiscoError::invalid(
                "grad-clip",
                self.grad_clip,
                "must be >= 0 (0 disables)",
            ));
        }
        probability("eps-start", self.eps_start)?;
        probability("eps-end", self.eps_end)?;
        probability("gamma", self.gamma)?;
        if !(self.target_tau.is_finite() && self.target_tau > 0.0 && self.target_tau <= 1.0) {
            return Err(DiscoError::invalid("target-tau", self.target_tau, "must lie in (0, 1]"));
        }
        if self.replay < self.batch {
            return Err(DiscoError::invalid(
                "replay",
                self.replay,
                format!(
                    "the replay buffer must hold at least one batch ({} transitions)",
                    self.batch
                ),
            ));
        }
        self.unit.check()
    }

    /// Epsilon at an iteration: linear from `eps_start` to `eps_end` over `eps_decay`.
    pub fn epsilon(&self, iteration: usize) -> f32 {
        if self.eps_decay == 0 || iteration >= self.eps_decay {
            return self.eps_end;
        }
        let f = iteration as f32 / self.eps_decay as f32;
        self.eps_start + (self.eps_end - self.eps_start) * f
    }
}

/// The trainer's flags; each overrides the figure's default when given.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TrainArgs {
    /// Training iterations (one batch of episodes and one gradient step each)
    /// [default: the figure's budget, read off the paper]
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Episodes per training batch [default: 32]
    #[arg(long)]
    pub batch: Option<usize>,
    /// Optimizer for both networks [default: adam]
    #[arg(long, value_enum)]
    pub optimizer: Option<OptimizerKind>,
    /// Learning rate [default: 1e-3]
    #[arg(long)]
    pub lr: Option<f32>,
    /// Gradient-norm clip per network, 0 disables [default: 10]
    #[arg(long)]
    pub grad_clip: Option<f32>,
    /// Hidden width of the C-Net [default: 64]
    #[arg(long)]
    pub c_hidden: Option<usize>,
    /// Hidden width of the A-Net's two hidden layers [default: 64]
    #[arg(long)]
    pub a_hidden: Option<usize>,
    /// Exploration epsilon at the start [default: 1.0]
    #[arg(long)]
    pub eps_start: Option<f32>,
    /// Exploration epsilon after the decay [default: 0.05]
    #[arg(long)]
    pub eps_end: Option<f32>,
    /// Iterations of linear epsilon decay [default: 5000]
    #[arg(long)]
    pub eps_decay: Option<usize>,
    /// Standard deviation of the DRU / ST-DRU noise [default: 2]
    #[arg(long)]
    pub sigma: Option<f32>,
    /// Gumbel-Softmax temperature for GS / ST-GS [default: 1]
    #[arg(long)]
    pub tau: Option<f32>,
    /// Evaluate every this many iterations [default: the paper's protocol]
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// Episodes per evaluation [default: the paper's protocol]
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Discount factor, multi-step environments [default: 0.95]
    #[arg(long)]
    pub gamma: Option<f32>,
    /// Soft target-update weight tau, multi-step environments [default: 0.01]
    #[arg(long)]
    pub target_tau: Option<f32>,
    /// Replay buffer capacity in transitions, multi-step environments [default: 50000]
    #[arg(long)]
    pub replay: Option<usize>,
    /// Transitions collected before the first update, multi-step environments [default: 1000]
    #[arg(long)]
    pub learning_starts: Option<usize>,
    /// Messages drawn per sender observation for the message entropy and speaker consistency at each evaluation [default: 4]
    #[arg(long)]
    pub metric_draws: Option<usize>,
    /// Receiver contexts averaged for the causal influence at each evaluation [default: 8]
    #[arg(long)]
    pub metric_contexts: Option<usize>,
}

impl TrainArgs {
    /// Applies the flags that were given onto `cfg`.
    pub fn apply(&self, cfg: &mut TrainConfig) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { cfg.$f = v; } )* };
        }
        set!(
            iterations,
            batch,
            optimizer,
            lr,
            grad_clip,
            c_hidden,
            a_hidden,
            eps_start,
            eps_end,
            eps_decay,
            eval_every,
            eval_episodes,
            gamma,
            target_tau,
            replay,
            learning_starts,
            metric_draws,
            metric_contexts
        );
        if let Some(s) = self.sigma {
            cfg.unit.sigma = s;
        }
        if let Some(t) = self.tau {
            cfg.unit.tau = t;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_pass_and_bad_values_name_themselves() {
        TrainConfig::default().check().unwrap();
        type Case = (Box<dyn Fn(&mut TrainConfig)>, &'static str);
        let cases: Vec<Case> = vec![
            (Box::new(|c| c.iterations = 0), "iterations"),
            (Box::new(|c| c.lr = -1.0), "lr"),
            (Box::new(|c| c.lr = f32::NAN), "lr"),
            (Box::new(|c| c.eps_end = 1.5), "eps-end"),
            (Box::new(|c| c.unit.sigma = 0.0), "sigma"),
            (Box::new(|c| c.unit.tau = -2.0), "tau"),
            (Box::new(|c| c.batch = 0), "batch"),
            (Box::new(|c| c.replay = 8), "replay"),
            (Box::new(|c| c.metric_draws = 0), "metric-draws"),
            (Box::new(|c| c.metric_contexts = 0), "metric-contexts"),
        ];
        for (f, name) in cases {
            let mut c = TrainConfig::default();
            f(&mut c);
            let e = c.check().unwrap_err().to_string();
            assert!(e.contains(name), "{e} should name {name}");
        }
    }

    /// Every flag reaches the config: a flag that parses but is dropped would be a
    /// silent default.
    #[test]
    fn every_flag_overrides_its_default() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            train: TrainArgs,
        }
        let cli = Cli::parse_from([
            "x",
            "--iterations=7",
            "--batch=3",
            "--optimizer=rmsprop",
            "--lr=0.5",
            "--grad-clip=2",
            "--c-hidden=5",
            "--a-hidden=6",
            "--eps-start=0.9",
            "--eps-end=0.2",
            "--eps-decay=11",
            "--sigma=1.5",
            "--tau=0.5",
            "--eval-every=13",
            "--eval-episodes=17",
            "--gamma=0.5",
            "--target-tau=0.3",
            "--replay=99",
            "--learning-starts=19",
            "--metric-draws=23",
            "--metric-contexts=29",
        ]);
        let mut c = TrainConfig::default();
        cli.train.apply(&mut c);
        let want = TrainConfig {
            iterations: 7,
            batch: 3,
            optimizer: OptimizerKind::Rmsprop,
            lr: 0.5,
            grad_clip: 2.0,
            c_hidden: 5,
            a_hidden: 6,
            eps_start: 0.9,
            eps_end: 0.2,
            eps_decay: 11,
            unit: UnitParams { sigma: 1.5, tau: 0.5 },
            eval_every: 13,
            eval_episodes: 17,
            gamma: 0.5,
            target_tau: 0.3,
            replay: 99,
            learning_starts: 19,
            metric_draws: 23,
            metric_contexts: 29,
        };
        assert_eq!(c, want);
    }

    #[test]
    fn epsilon_decays_linearly_then_holds() {
        let c = TrainConfig {
            eps_start: 1.0,
            eps_end: 0.1,
            eps_decay: 100,
            ..TrainConfig::default()
        };
        assert_eq!(c.epsilon(0), 1.0);
        assert!((c.epsilon(50) - 0.55).abs() < 1e-6);
        assert_eq!(c.epsilon(100), 0.1);
        assert_eq!(c.epsilon(10_000), 0.1);
    }

    #[test]
    fn config_round_trips_through_json_with_defaults_filled_in() {
        let c: TrainConfig = serde_json::from_str(r#"{"lr": 0.01}"#).unwrap();
        assert_eq!(c.lr, 0.01);
        assert_eq!(c.batch, TrainConfig::default().batch);
        let back: TrainConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        assert!(serde_json::from_str::<TrainConfig>(r#"{"lrr": 0.01}"#).is_err());
    }
}
