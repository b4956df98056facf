//! Every hyperparameter of the suite, in one place, with its default and its flag.
//!
//! The paper gives no hyperparameters (its authors ran RLlib's DQN and published
//! no code), so **every default below is ours**; the README lists them. They are
//! identical for all five units, as in the paper (section 5).
//!
//! Each hyperparameter is declared once, in [`crate::with_hyperparameters`]
//! below: its doc (which is also its `--help`), its type, its default, its
//! flag and its range check. From that one line come the field of
//! [`TrainConfig`], its `Default` and its check here, and the flag of a
//! command line built on this crate (the `disco` suite's `TrainArgs`, the
//! default in its help). A figure starts from [`TrainConfig::default`],
//! applies its own budget, then the user's flags, and validates the result
//! once into a [`Checked`] config, the only form the trainers take. The
//! resolved config is written next to the results and logged to the
//! recording.

use serde::{Deserialize, Serialize};

use crate::communication::units::UnitParams;
use crate::error::{DiscoError, Result};
use crate::learning::dqn::{LossKind, Regime, ReinforceBaseline};
use crate::networks::{ClipMode, NetModel, OptimizerKind};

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

/// How a unit's parameter (the DRU's sigma, the Gumbel-Softmax's tau)
/// changes over training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// The start value throughout.
    Constant,
    /// From the start to the end value in equal steps.
    Linear,
    /// From the start to the end value by a constant factor per iteration.
    Exponential,
}

crate::named::named!(Schedule, "schedule", [Constant => "constant", Linear => "linear", Exponential => "exponential"]);

impl Schedule {
    /// The value at fraction `f` in [0, 1] of the schedule's span.
    pub fn at(self, start: f32, end: f32, f: f64) -> f32 {
        let (s, e) = (f64::from(start), f64::from(end));
        let v = match self {
            Schedule::Constant => s,
            Schedule::Linear => s + (e - s) * f,
            Schedule::Exponential => s * (e / s).powf(f),
        };
        v as f32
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

fn momentum_range(name: &'static str, v: f32) -> Result<()> {
    if !(v.is_finite() && (0.0..1.0).contains(&v)) {
        return Err(DiscoError::invalid(name, v, "must lie in [0, 1) (0: plain SGD)"));
    }
    Ok(())
}

fn unit_interval(name: &'static str, v: f32) -> Result<()> {
    if !(v.is_finite() && v > 0.0 && v <= 1.0) {
        return Err(DiscoError::invalid(name, v, "must lie in (0, 1]"));
    }
    Ok(())
}

/// Makes [`TrainConfig`] from the one declaration ([`crate::with_hyperparameters`]).
macro_rules! train_config {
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

/// The one declaration of every hyperparameter, handed to the macro
/// `$callback` as `doc; name: Type = default, "flag", "default as --help
/// shows it", check;` lines: this crate makes [`TrainConfig`] of it, and a
/// command line its flags (the `disco` suite's `TrainArgs`, one flag per
/// line, the doc its `--help`). The types are named as this module imports
/// them (`Regime`, `OptimizerKind`, `ClipMode`, `LossKind`, `NetModel`): the caller has
/// them in scope. The defaults and checks are only this crate's.
#[macro_export]
macro_rules! with_hyperparameters {
    ($callback:ident) => {
        $callback! {

            /// Training regime: dial (DIAL's own: a fresh batch of episodes per gradient step on the Matrix games, one step and one update on the speaker-listener) or rllib (RLlib 1.x's DQN: prioritized replay, double Q, dueling head, Huber loss, hard target copies, and RLlib's defaults for every flag not given)
            regime: Regime = Regime::Dial, "regime", "dial", any;
            /// Training iterations (dial: one batch of episodes and one gradient step each, one environment step for multi-step environments; rllib: --timesteps-per-iteration environment timesteps)
            iterations: usize = 100_000, "iterations", "the figure's budget, read off the paper", positive;
            /// Environment timesteps per training iteration (RLlib's train()), rllib regime
            timesteps_per_iteration: usize = 4, "timesteps-per-iteration", "4", positive;
            /// Environment timesteps sampled per replay update (RLlib's rollout fragment; with --batch, RLlib's ratio of replayed to sampled transitions), rllib regime
            rollout_fragment: usize = 4, "rollout-fragment", "4", positive;
            /// Episodes per training batch (DIAL: 32 parallel episodes; replayed transitions per update in multi-step environments)
            batch: usize = 32, "batch", "32", positive;
            /// Optimizer for both networks
            optimizer: OptimizerKind = OptimizerKind::Adam, "optimizer", "adam (switch riddle: rmsprop)", any;
            /// Learning rate
            lr: f32 = 1e-3, "lr", "1e-3 (rllib: 5e-4; switch riddle: 5e-4)", finite_positive;
            /// Adam's epsilon, added to the root of its second moment (RLlib 1.x DQN's adam_epsilon): far above a component's gradient, Adam's step shrinks with that gradient as SGD's does; --optimizer adam only
            adam_eps: f32 = 1e-8, "adam-eps", "1e-8", finite_positive;
            /// SGD's momentum mu, PyTorch's form (buf <- mu buf + g, theta -= lr buf; 0: plain SGD); --optimizer sgd only
            momentum: f32 = 0.0, "momentum", "0", momentum_range;
            /// One gradient step every this many training iterations: the others play as usual and take no step (the Matrix games discard their batch's gradient), so lr x updates shrinks by this factor at the same budget; the dial regime's Matrix games and speaker-listener
            update_every: usize = 1, "update-every", "1", positive;
            /// Gradient clip per network, 0 disables: the largest global L2 norm (--clip norm) or the largest absolute component (--clip value)
            grad_clip: f32 = 10.0, "grad-clip", "10 (rllib: 40; switch riddle: 10, per component)", non_negative;
            /// How --grad-clip limits the gradient: norm (rescale the whole gradient) or value (clamp each component, as DIAL's code does)
            clip: ClipMode = ClipMode::Norm, "clip", "norm (switch riddle: value)", any;
            /// Both networks' family: dial (ours: ReLU, --c-hidden and --a-hidden wide, PyTorch's initialiser) or rllib (RLlib 1.x's default DQN model: two tanh hidden layers of 256 with its normc initialiser, a dueling head's layers Xavier-uniform; --c-hidden and --a-hidden are the dial model's)
            model: NetModel = NetModel::Dial, "model", "dial (rllib: rllib)", any;
            /// Hidden width of the C-Net (one hidden layer)
            c_hidden: usize = 64, "c-hidden", "64", positive;
            /// Hidden width of the A-Net's two hidden layers (the Switch Riddle: every embedding, GRU state and the head's layer)
            a_hidden: usize = 64, "a-hidden", "64 (switch riddle: 128)", positive;
            /// Plain L2 weight decay: weight-decay x theta added to each gradient (after the clip), 0 disables
            weight_decay: f32 = 0.0, "weight-decay", "0", non_negative;
            /// Exploration epsilon at the start
            eps_start: f32 = 1.0, "eps-start", "1.0 (switch riddle: 0.05)", probability;
            /// Exploration epsilon after the decay
            eps_end: f32 = 0.05, "eps-end", "0.05 (rllib: 0.02; switch riddle: 0.05)", probability;
            /// Steps over which epsilon decays linearly from start to end: iterations in the dial regime, environment timesteps in the rllib regime
            eps_decay: usize = 5_000, "eps-decay", "5000 (rllib: 10000 timesteps; switch riddle: 0)", any;
            /// Standard deviation of the DRU / ST-DRU noise
            sigma: f32 = 2.0, "sigma", "2", finite_positive;
            /// Gumbel-Softmax temperature for GS / ST-GS
            tau: f32 = 1.0, "tau", "1", finite_positive;
            /// How the DRU / ST-DRU noise changes over training: constant (--sigma throughout), linear or exponential decay from --sigma to --sigma-end over --schedule-iterations
            sigma_schedule: Schedule = Schedule::Constant, "sigma-schedule", "constant", any;
            /// The DRU noise's last value under a decaying --sigma-schedule (at most --sigma)
            sigma_end: f32 = 0.5, "sigma-end", "0.5", finite_positive;
            /// How the Gumbel-Softmax temperature changes over training (GS, ST-GS): constant (--tau throughout), linear or exponential decay from --tau to --tau-end over --schedule-iterations
            tau_schedule: Schedule = Schedule::Constant, "tau-schedule", "constant", any;
            /// The temperature's last value under a decaying --tau-schedule (at most --tau)
            tau_end: f32 = 0.5, "tau-end", "0.5", finite_positive;
            /// Iterations over which the --sigma-schedule and --tau-schedule decay, then stay at their end (0: the whole budget, --iterations)
            schedule_iterations: usize = 0, "schedule-iterations", "0 (the whole budget)", any;
            /// The score-function (reinforce) method's baseline b in (L - b) d log p(m | x): mean (a running mean of the senders' losses, updated after each step, so b never depends on the draw it corrects) or none
            reinforce_baseline: ReinforceBaseline = ReinforceBaseline::Mean, "reinforce-baseline", "mean", any;
            /// The running mean's rate: b <- b + rate (batch mean - b) after every step (the first step sets b to its batch's mean)
            reinforce_baseline_rate: f32 = 0.01, "reinforce-baseline-rate", "0.01", unit_interval;
            /// Entropy bonus of the score-function method: entropy-coef x the entropy of each sent bit is subtracted from its loss (0: none)
            entropy_coef: f32 = 0.0, "entropy-coef", "0", non_negative;
            /// The score-function method samples its messages in evaluation too (by default it sends the most likely message, H(x))
            reinforce_sample_eval: bool = false, "reinforce-sample-eval", "false", any;
            /// Evaluate every this many iterations
            eval_every: usize = 100, "eval-every", "the paper's protocol", positive;
            /// Episodes per evaluation
            eval_episodes: usize = 100, "eval-episodes", "the paper's protocol", positive;
            /// Discount factor, multi-step environments (the Switch Riddle: 1, DIAL's)
            gamma: f32 = 0.95, "gamma", "0.95 (rllib: 0.99; switch riddle: 1)", probability;
            /// Soft target-update weight tau (paper Eq. 3), multi-step environments
            target_tau: f32 = 0.01, "target-tau", "0.01", unit_interval;
            /// Copy the online networks into the target networks every this many environment timesteps (the Switch Riddle: iterations; 0: the soft update with --target-tau after every update), multi-step environments
            target_update_every: usize = 0, "target-update-every", "0 (rllib: 500; switch riddle: 100 iterations)", any;
            /// Double-Q targets: the online network picks the next action, the target network values it (multi-step environments; the one-step Matrix games do not bootstrap)
            double_q: bool = false, "double-q", "false (rllib: true)", any;
            /// Hidden width of each stream of a dueling Q head, Q = V + A - mean(A) (0: a plain linear output layer)
            dueling: usize = 0, "dueling", "0 (rllib: 256)", any;
            /// TD loss: mse (squared error) or huber (delta 1, the error's gradient clipped at 1)
            loss: LossKind = LossKind::Mse, "loss", "mse (rllib: huber)", any;
            /// Replay buffer capacity in transitions (joint episodes on the Matrix games), replay regimes
            replay: usize = 50_000, "replay", "50000", positive;
            /// Transitions collected before the first update, replay regimes (at most --replay)
            learning_starts: usize = 1_000, "learning-starts", "1000", any;
            /// Prioritized replay exponent alpha, draws by p^alpha (0: uniform replay)
            prioritized_alpha: f32 = 0.0, "prioritized-alpha", "0 (rllib: 0.6)", non_negative;
            /// Prioritized replay importance-weight exponent beta
            prioritized_beta: f32 = 0.4, "prioritized-beta", "0.4", probability;
            /// Messages drawn per sender observation for the message entropy and speaker consistency at each evaluation
            metric_draws: usize = 4, "metric-draws", "4", positive;
            /// Receiver contexts averaged for the causal influence at each evaluation
            metric_contexts: usize = 8, "metric-contexts", "8", positive;
            /// Episodes of the fixed probe batch whose senders' gradient estimates are compared with the exact gradient at each evaluation (the Matrix games; 0 switches the gradient diagnostics off)
            grad_probe_episodes: usize = 1, "grad-probe-episodes", "1", any;
            /// Draws of the unit's gradient estimate per probe sender at each evaluation (at least 2: they measure its variance)
            grad_draws: usize = 32, "grad-draws", "32", positive;
        }
    };
}

with_hyperparameters!(train_config);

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
        for (flag, schedule, start, end) in [
            ("sigma-end", self.sigma_schedule, self.sigma, self.sigma_end),
            ("tau-end", self.tau_schedule, self.tau, self.tau_end),
        ] {
            if schedule != Schedule::Constant && end > start {
                return Err(DiscoError::invalid(
                    flag,
                    end,
                    format!("a {schedule} schedule decays: its end must not be above its start ({start})"),
                ));
            }
        }
        if self.adam_eps != crate::networks::OPT_EPS && self.optimizer != OptimizerKind::Adam {
            return Err(DiscoError::invalid(
                "adam-eps",
                self.adam_eps,
                format!("only Adam reads it, and the optimizer is {}", self.optimizer),
            ));
        }
        if self.momentum > 0.0 && self.optimizer != OptimizerKind::Sgd {
            return Err(DiscoError::invalid(
                "momentum",
                self.momentum,
                format!(
                    "only SGD reads it (--optimizer sgd), and the optimizer is {}",
                    self.optimizer
                ),
            ));
        }
        let d = TrainConfig::default();
        if self.model == NetModel::Rllib && (self.c_hidden != d.c_hidden || self.a_hidden != d.a_hidden) {
            return Err(DiscoError::invalid(
                "model",
                "rllib",
                format!(
                    "RLlib's model has its own widths ({:?}); --c-hidden and --a-hidden are the dial model's",
                    NetModel::RLLIB_HIDDEN
                ),
            ));
        }
        if self.update_every > 1 && self.regime != Regime::Dial {
            return Err(DiscoError::invalid(
                "update-every",
                self.update_every,
                "the rllib regime updates once per --rollout-fragment timesteps: use that, or --regime dial",
            ));
        }
        if self.grad_draws < 2 {
            return Err(DiscoError::invalid(
                "grad-draws",
                self.grad_draws,
                "the gradient diagnostics need at least 2 draws to measure a variance",
            ));
        }
        self.unit_params().check()
    }

    /// Sets the regime and the values it brings (the module doc of
    /// [`crate::learning::dqn`]). `dial` restores our defaults; `rllib` takes RLlib
    /// 1.x's DQN defaults (where the paper is silent): Adam lr 5e-4
    /// (eps 1e-8, as ours), gradient clip 40, train batch 32, epsilon 1.0 ->
    /// 0.02 over 10,000 timesteps, a 50,000-transition prioritized buffer
    /// (alpha 0.6, beta 0.4) learning after 1,000 timesteps, double Q, a
    /// dueling head of 256, the Huber loss, gamma 0.99, the target copied
    /// every 500 timesteps, rollout fragments of 4, and RLlib's default
    /// model (`--model rllib`, [`NetModel::Rllib`]). Budgets, evaluation,
    /// network widths, the units' sigma and tau and the metrics stay.
    pub fn set_regime(&mut self, regime: Regime) {
        let d = TrainConfig::default();
        let base = match regime {
            Regime::Dial => d,
            Regime::Rllib => TrainConfig {
                regime: Regime::Rllib,
                optimizer: OptimizerKind::Adam,
                lr: 5e-4,
                grad_clip: 40.0,
                batch: 32,
                eps_start: 1.0,
                eps_end: 0.02,
                eps_decay: 10_000,
                replay: 50_000,
                learning_starts: 1_000,
                prioritized_alpha: 0.6,
                prioritized_beta: 0.4,
                double_q: true,
                dueling: 256,
                loss: LossKind::Huber,
                gamma: 0.99,
                target_update_every: 500,
                timesteps_per_iteration: 4,
                rollout_fragment: 4,
                model: NetModel::Rllib,
                ..d
            },
        };
        *self = TrainConfig {
            iterations: self.iterations,
            eval_every: self.eval_every,
            eval_episodes: self.eval_episodes,
            c_hidden: self.c_hidden,
            a_hidden: self.a_hidden,
            sigma: self.sigma,
            tau: self.tau,
            metric_draws: self.metric_draws,
            metric_contexts: self.metric_contexts,
            grad_probe_episodes: self.grad_probe_episodes,
            grad_draws: self.grad_draws,
            ..base
        };
    }

    /// Validates the config into the form trainers take.
    pub fn checked(self) -> Result<Checked<TrainConfig>> {
        self.check()?;
        Ok(Checked(self))
    }

    /// The optimizer's parameters beyond its kind and learning rate.
    pub fn optimizer_params(&self) -> crate::networks::OptimizerParams {
        crate::networks::OptimizerParams {
            adam_eps: self.adam_eps,
            momentum: self.momentum,
        }
    }

    /// Whether iteration `iteration` (0-based) takes a gradient step: every
    /// `update_every`-th, starting with the first.
    pub fn updates_at(&self, iteration: usize) -> bool {
        iteration.is_multiple_of(self.update_every.max(1))
    }

    /// The discretization units' parameters.
    pub fn unit_params(&self) -> UnitParams {
        UnitParams {
            sigma: self.sigma,
            tau: self.tau,
            sample_eval: self.reinforce_sample_eval,
        }
    }

    /// The units' parameters at training iteration `iteration` (0-based):
    /// [`TrainConfig::unit_params`] with sigma and tau on their schedules.
    pub fn unit_params_at(&self, iteration: usize) -> UnitParams {
        let span = if self.schedule_iterations == 0 {
            self.iterations
        } else {
            self.schedule_iterations
        };
        let f = (iteration as f64 / span.max(1) as f64).min(1.0);
        UnitParams {
            sigma: self.sigma_schedule.at(self.sigma, self.sigma_end, f),
            tau: self.tau_schedule.at(self.tau, self.tau_end, f),
            ..self.unit_params()
        }
    }

    /// Whether a unit's parameters change during training.
    pub fn has_unit_schedule(&self) -> bool {
        self.sigma_schedule != Schedule::Constant || self.tau_schedule != Schedule::Constant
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
            (Box::new(|c| c.grad_draws = 1), "grad-draws"),
            (Box::new(|c| c.replay = 8), "replay"),
            (Box::new(|c| c.metric_draws = 0), "metric-draws"),
            (Box::new(|c| c.metric_contexts = 0), "metric-contexts"),
            (Box::new(|c| c.entropy_coef = -0.1), "entropy-coef"),
            (Box::new(|c| c.reinforce_baseline_rate = 0.0), "reinforce-baseline-rate"),
            (Box::new(|c| c.sigma_end = 0.0), "sigma-end"),
            (Box::new(|c| c.adam_eps = 0.0), "adam-eps"),
            (Box::new(|c| c.momentum = 1.0), "momentum"),
            (Box::new(|c| c.momentum = 0.9), "momentum"),
            (Box::new(|c| c.update_every = 0), "update-every"),
            (
                Box::new(|c| (c.regime, c.update_every) = (Regime::Rllib, 2)),
                "update-every",
            ),
            (
                Box::new(|c| (c.optimizer, c.adam_eps) = (OptimizerKind::Rmsprop, 1e-4)),
                "adam-eps",
            ),
            (
                Box::new(|c| (c.tau_schedule, c.tau_end) = (Schedule::Linear, 1.5)),
                "tau-end",
            ),
            (
                Box::new(|c| (c.sigma_schedule, c.sigma_end) = (Schedule::Exponential, 3.0)),
                "sigma-end",
            ),
        ];
        for (f, name) in cases {
            let mut c = TrainConfig::default();
            f(&mut c);
            let e = c.check().unwrap_err().to_string();
            assert!(e.contains(name), "{e} should name {name}");
        }
        // The new optimiser flags pass with the optimizer that reads them.
        let sgd = TrainConfig {
            optimizer: OptimizerKind::Sgd,
            momentum: 0.9,
            ..TrainConfig::default()
        };
        assert!(sgd.checked().is_ok());
        let eps = TrainConfig {
            adam_eps: 1e-4,
            update_every: 11,
            ..TrainConfig::default()
        };
        assert!((0..33).filter(|&i| eps.updates_at(i)).eq([0, 11, 22]));
        assert!(eps.checked().is_ok());
        // Learning may start exactly when the buffer is full, not later.
        let edge = TrainConfig {
            learning_starts: 50_000,
            ..TrainConfig::default()
        };
        assert!(edge.checked().is_ok());
    }

    /// Linear and exponential decay from the start to the end over the span
    /// (the budget, or --schedule-iterations), then the end; constant stays.
    #[test]
    fn unit_schedules_decay_from_start_to_end_then_hold() {
        let mut c = TrainConfig {
            iterations: 100,
            sigma: 2.0,
            sigma_end: 0.5,
            sigma_schedule: Schedule::Linear,
            tau: 1.0,
            tau_end: 0.25,
            tau_schedule: Schedule::Exponential,
            ..TrainConfig::default()
        };
        c.check().unwrap();
        let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
        let p = |c: &TrainConfig, i| c.unit_params_at(i);
        assert!(close(p(&c, 0).sigma, 2.0) && close(p(&c, 0).tau, 1.0));
        assert!(close(p(&c, 50).sigma, 1.25) && close(p(&c, 50).tau, 0.5));
        assert!(close(p(&c, 100).sigma, 0.5) && close(p(&c, 100).tau, 0.25));
        assert!(close(p(&c, 500).sigma, 0.5) && close(p(&c, 500).tau, 0.25));
        c.schedule_iterations = 10;
        assert!(close(p(&c, 5).sigma, 1.25) && close(p(&c, 20).tau, 0.25));
        let constant = TrainConfig::default();
        assert!(!constant.has_unit_schedule());
        assert_eq!(constant.unit_params_at(12_345), constant.unit_params());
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
