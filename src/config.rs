//! Every hyperparameter of the suite, in one place, with its default and its flag.
//!
//! The paper gives no hyperparameters (its authors ran RLlib's DQN and published
//! no code), so **every default below is ours**; the README lists them. They are
//! identical for all five units, as in the paper (section 5).
//!
//! Each hyperparameter is declared once, in the `hyperparameters!` invocation
//! below: its doc (which is also its `--help`), its type, its default, its
//! flag and its range check. From that one line come the field of
//! [`TrainConfig`], its `Default`, the flag of [`TrainArgs`] (with the default
//! in its help) and the check. A figure starts from [`TrainConfig::default`],
//! applies its own budget, then the user's flags ([`TrainArgs::apply`]), and
//! validates the result once into a [`Checked`] config, the only form the
//! trainers take. The resolved config is written next to the results and
//! logged to the recording.

use serde::{Deserialize, Serialize};

use crate::discretize::UnitParams;
use crate::error::{DiscoError, Result};
use crate::nn::OptimizerKind;

/// A value that passed its checks: only [`TrainConfig::checked`] (and the
/// like for other configs) makes one, so whoever holds it need not check again.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Checked<T>(T);

impl<T> std::ops::Deref for Checked<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> Checked<T> {
    /// The checked value, to change and check again.
    pub fn into_inner(self) -> T {
        self.0
    }
}

/// No range to check.
fn any<T>(_: &'static str, _: T) -> Result<()> {
    Ok(())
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

fn finite_positive(name: &'static str, v: f32) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        return Err(DiscoError::invalid(name, v, "must be a finite number > 0"));
    }
    Ok(())
}

fn non_negative(name: &'static str, v: f32) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(DiscoError::invalid(
            name,
            v,
            "must be a finite number >= 0 (0 disables)",
        ));
    }
    Ok(())
}

fn unit_interval(name: &'static str, v: f32) -> Result<()> {
    if !(v.is_finite() && v > 0.0 && v <= 1.0) {
        return Err(DiscoError::invalid(name, v, "must lie in (0, 1]"));
    }
    Ok(())
}

/// Declares every hyperparameter once: `doc; name: Type = default, "flag",
/// "default as --help shows it", check;`.
macro_rules! hyperparameters {
    ($( $(#[doc = $doc:literal])+ $field:ident : $ty:ty = $default:expr, $flag:literal, $shown:literal, $check:path; )+) => {
        /// The DIAL trainer's hyperparameters (each declared once, see the module doc).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct TrainConfig {
            $( $(#[doc = $doc])+ pub $field: $ty, )+
        }

        impl Default for TrainConfig {
            fn default() -> Self {
                Self { $( $field: $default, )+ }
            }
        }

        /// The trainer's flags; each overrides the figure's default when given.
        #[derive(Debug, Clone, Default, clap::Args)]
        pub struct TrainArgs {
            $(
                $(#[doc = $doc])+
                #[arg(long = $flag, help = concat!($($doc),+, " [default: ", $shown, "]").trim_start())]
                pub $field: Option<$ty>,
            )+
        }

        impl TrainArgs {
            /// Applies the flags that were given onto `cfg`.
            pub fn apply(&self, cfg: &mut TrainConfig) {
                $( if let Some(v) = self.$field.clone() { cfg.$field = v; } )+
            }
        }

        impl TrainConfig {
            /// Each value's own range check, naming its flag.
            fn check_each(&self) -> Result<()> {
                $( $check($flag, self.$field.clone())?; )+
                Ok(())
            }

            /// Every flag name, in declaration order.
            pub const FLAGS: &'static [&'static str] = &[$( $flag ),+];
        }
    };
}

hyperparameters! {
    /// Training iterations (one batch of episodes and one gradient step each; one environment step for multi-step environments)
    iterations: usize = 100_000, "iterations", "the figure's budget, read off the paper", positive;
    /// Episodes per training batch (DIAL: 32 parallel episodes; replayed transitions per update in multi-step environments)
    batch: usize = 32, "batch", "32", positive;
    /// Optimizer for both networks
    optimizer: OptimizerKind = OptimizerKind::Adam, "optimizer", "adam", any;
    /// Learning rate
    lr: f32 = 1e-3, "lr", "1e-3", finite_positive;
    /// Global gradient-norm clip per network, 0 disables
    grad_clip: f32 = 10.0, "grad-clip", "10", non_negative;
    /// Hidden width of the C-Net (one hidden layer)
    c_hidden: usize = 64, "c-hidden", "64", positive;
    /// Hidden width of the A-Net's two hidden layers
    a_hidden: usize = 64, "a-hidden", "64", positive;
    /// Exploration epsilon at iteration 0
    eps_start: f32 = 1.0, "eps-start", "1.0", probability;
    /// Exploration epsilon after the decay
    eps_end: f32 = 0.05, "eps-end", "0.05", probability;
    /// Iterations over which epsilon decays linearly from start to end
    eps_decay: usize = 5_000, "eps-decay", "5000", any;
    /// Standard deviation of the DRU / ST-DRU noise
    sigma: f32 = 2.0, "sigma", "2", finite_positive;
    /// Gumbel-Softmax temperature for GS / ST-GS
    tau: f32 = 1.0, "tau", "1", finite_positive;
    /// Evaluate every this many iterations
    eval_every: usize = 100, "eval-every", "the paper's protocol", positive;
    /// Episodes per evaluation
    eval_episodes: usize = 100, "eval-episodes", "the paper's protocol", positive;
    /// Discount factor, multi-step environments
    gamma: f32 = 0.95, "gamma", "0.95", probability;
    /// Soft target-update weight tau (paper Eq. 3), multi-step environments
    target_tau: f32 = 0.01, "target-tau", "0.01", unit_interval;
    /// Replay buffer capacity in transitions, multi-step environments
    replay: usize = 50_000, "replay", "50000", positive;
    /// Transitions collected before the first update, multi-step environments (at most --replay)
    learning_starts: usize = 1_000, "learning-starts", "1000", any;
    /// Messages drawn per sender observation for the message entropy and speaker consistency at each evaluation
    metric_draws: usize = 4, "metric-draws", "4", positive;
    /// Receiver contexts averaged for the causal influence at each evaluation
    metric_contexts: usize = 8, "metric-contexts", "8", positive;
}

impl TrainConfig {
    /// Turns every out-of-range value, and every pair of values that cannot
    /// work together, into a clear error naming the flag.
    pub fn check(&self) -> Result<()> {
        self.check_each()?;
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
        if self.learning_starts > self.replay {
            return Err(DiscoError::invalid(
                "learning-starts",
                self.learning_starts,
                format!(
                    "learning would start after more transitions than the replay buffer holds ({}), so it never would",
                    self.replay
                ),
            ));
        }
        self.unit_params().check()
    }

    /// Validates the config into the form trainers take.
    pub fn checked(self) -> Result<Checked<TrainConfig>> {
        self.check()?;
        Ok(Checked(self))
    }

    /// The discretization units' parameters.
    pub fn unit_params(&self) -> UnitParams {
        UnitParams {
            sigma: self.sigma,
            tau: self.tau,
        }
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
            (Box::new(|c| c.sigma = 0.0), "sigma"),
            (Box::new(|c| c.tau = -2.0), "tau"),
            (Box::new(|c| c.grad_clip = f32::INFINITY), "grad-clip"),
            (Box::new(|c| c.target_tau = 0.0), "target-tau"),
            (Box::new(|c| c.learning_starts = 50_001), "learning-starts"),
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
        // Learning may start exactly when the buffer is full, not later.
        let edge = TrainConfig {
            learning_starts: 50_000,
            ..TrainConfig::default()
        };
        assert!(edge.checked().is_ok());
    }

    /// Every declared hyperparameter is a flag of its own, with its default in its help.
    #[test]
    fn every_hyperparameter_is_a_documented_flag() {
        use clap::CommandFactory;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            train: TrainArgs,
        }
        let cmd = Cli::command();
        let longs: Vec<&str> = cmd.get_arguments().filter_map(|a| a.get_long()).collect();
        assert_eq!(longs, TrainConfig::FLAGS);
        for a in cmd.get_arguments() {
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            assert!(help.contains("[default: "), "--{:?}: {help}", a.get_long());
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
            sigma: 1.5,
            tau: 0.5,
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
