//! DIAL on the Switch Riddle: recurrent agents that share one network, a
//! one-bit message from the agent in the room on day t to the agent in the
//! room on day t + 1, and the TD loss's gradient flowing back through time and
//! across agents through every message (the network and the training of
//! DIAL's paper and its authors' code, which is the reference where the
//! accounts of it differ).
//!
//! One iteration (as DIAL trains) plays `batch` episodes in parallel. Every day every
//! agent's row goes through the online network (rows are agent x episode, so
//! one product serves all agents); the agent in the room acts epsilon-greedily
//! over {None, Tell} and everyone else does None; the room agent's message
//! logit goes through the unit (training mode, fresh noise) and the channel to
//! the next day's room agent. Everyone else, and the room agent on day 1,
//! hears the empty message 0.5 (DIAL's code: an empty slot through the
//! receiver's sigmoid). The target network plays along on the same
//! observations with its own state and its own messages, and gives each
//! day's bootstrap value: the largest target Q over the actions valid for
//! that agent that day. Then the TD loss of every live (agent, day) is
//! backpropagated from the last day to the first; the message of day t gets
//! the gradient that day t + 1's room agent got for its message input, and
//! nothing else trains it. The gradient is scaled by 1 / (n x batch), clipped
//! (`--clip value`: each component to +-10, DIAL's code), and one RMSProp step
//! is taken; the target is copied every `target_update_every` iterations.
//!
//! Our choices where the sources leave room (the book's choices page, its Switch Riddle rows):
//! - batch statistics for the message's batch norm everywhere (training,
//!   evaluation and the target network; the PyTorch port's choice), per
//!   (day, agent) over the batch's episodes, as in DIAL's training;
//! - the squared TD error of `--loss mse` (the port's; DIAL's code halves it,
//!   which RMSProp's normalisation all but cancels);
//! - the evaluation threshold of each unit (DRU: logit > 0, the paper's);
//! - ended episodes keep being stepped (as DIAL's code does) but add no loss;
//!   the gradient is the exact gradient of that loss, including what the batch
//!   norm couples across episodes.
//!
//! A "return" of this task is always normalised by the oracle: the
//! batch's mean reward over the oracle's mean reward on the same episodes.

use ndarray::{Array2, ArrayView2};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::communication::channel::Channel;
use crate::communication::metrics::CommMetrics;
use crate::communication::units::{DiscretizationUnit, Estimator, UnitKind, UnitMode};
use crate::environments::{SwitchAction, SwitchRiddle};
use crate::error::{DiscoError, Result};
use crate::learning::config::{Checked, TrainConfig};
use crate::learning::dqn::{Regime, TargetSchedule, TargetUpdate};
use crate::learning::task::{Evaluation, Protocol, Task, TrainWindow, Trainer};
use crate::networks::recurrent::{
    RecurrentInput, RecurrentNet, RecurrentScratch, RecurrentSpec, RecurrentState, StepCache,
};
use crate::networks::{soft_update, ClipMode, Optimizer, OptimizerKind};
use crate::rng::{derive_seed, rng_from_seed, Rng};

use super::agent::{greedy, send_backward, send_train, update, MessageCache};
use super::rial;

/// What an agent hears when nobody talks to it (DIAL's empty slot, 0.5).
pub const EMPTY_MESSAGE: f32 = 0.5;

/// GRU layers of the network (the paper's 2).
pub const GRU_LAYERS: usize = 2;

/// Codes of the previous-action input: day 1, None yesterday, Tell yesterday,
/// and a fourth row DIAL's code allocates and never uses.
pub const PREVIOUS_CODES: usize = 4;

/// Evaluation episodes whose messages are shown per evaluation.
const SHOWN_EPISODES: usize = 4;

/// The environment and message side of a Switch Riddle experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwitchSetup {
    /// Prisoners n (the paper: 3 and 4).
    pub agents: usize,
    /// Bits per message: the switch is one bit, so it is 1.
    pub bits: usize,
    /// The channel.
    pub channel: Channel,
}

impl SwitchSetup {
    /// Validates the setup.
    pub fn check(&self) -> Result<()> {
        SwitchRiddle::check(self.agents)?;
        if self.bits != 1 {
            return Err(DiscoError::invalid(
                "bits",
                self.bits,
                "the Switch Riddle's switch is one bit: the message width must be 1",
            ));
        }
        self.channel.check(self.bits)
    }

    /// T = 4n - 6.
    pub fn days(&self) -> usize {
        crate::environments::horizon(self.agents)
    }

    /// Rows of the decision table ([`table_row`]).
    pub fn table_rows(&self) -> usize {
        self.days() * 2 * 3 * 2
    }

    /// The config checks this task adds: DIAL's own regime, no dueling head,
    /// no prioritized replay (it learns from fresh episodes).
    pub fn check_config(&self, cfg: &TrainConfig) -> Result<()> {
        if cfg.regime != Regime::Dial {
            return Err(DiscoError::invalid(
                "regime",
                "rllib",
                "the Switch Riddle trains in DIAL's own regime (fresh batches of whole episodes, no replay): use --regime dial",
            ));
        }
        if cfg.update_every > 1 {
            return Err(DiscoError::invalid(
                "update-every",
                cfg.update_every,
                "the Switch Riddle updates after every batch of episodes (use 1)",
            ));
        }
        if cfg.entropy_coef > 0.0 {
            return Err(DiscoError::invalid(
                "entropy-coef",
                cfg.entropy_coef,
                "the Switch Riddle has no entropy bonus yet (it is the score-function method's; use 0)",
            ));
        }
        if cfg.dueling > 0 {
            return Err(DiscoError::invalid(
                "dueling",
                cfg.dueling,
                "the Switch Riddle's head gives Q-values and the message together; it has no dueling form (use 0)",
            ));
        }
        if cfg.prioritized_alpha > 0.0 {
            return Err(DiscoError::invalid(
                "prioritized-alpha",
                cfg.prioritized_alpha,
                "the Switch Riddle learns from fresh episodes, without a replay buffer to prioritize",
            ));
        }
        Ok(())
    }
}

/// The decision table's row of the room agent's situation and action: day
/// index, whether it was in the room before (0 first visit, 1 again), the
/// incoming message (0 none, on day 1; 1 bit 0; 2 bit 1) and its action
/// (0 None, 1 Tell). Columns are the message it sends (0, 1).
pub fn table_row(day: usize, again: bool, incoming: usize, action: usize) -> usize {
    ((day * 2 + usize::from(again)) * 3 + incoming) * 2 + action
}

/// The situation and action of a decision-table row ([`table_row`]'s inverse).
pub fn table_key(row: usize) -> (usize, bool, usize, usize) {
    (row / 12, (row / 6) % 2 == 1, (row / 2) % 3, row % 2)
}

/// The greedy one of None (0) and Tell (1) in row `r` (None on a tie).
fn greedy_action(q: ArrayView2<f32>, r: usize) -> usize {
    greedy(q.slice(ndarray::s![.., ..2]), r)
}

/// Row `r`'s message logit in the head's outputs: its third output, or for
/// RIAL (two message Q-values) their gap Q(1) - Q(0), whose sign is the
/// greedy bit ([`rial::bit_gaps`]).
fn message_logit(out: ArrayView2<f32>, r: usize) -> f32 {
    if out.ncols() == 4 {
        out[[r, 3]] - out[[r, 2]]
    } else {
        out[[r, 2]]
    }
}

/// The bit a message value reads as (evaluation messages are 0 or 1; the
/// continuous baseline's are read at 1/2).
fn bit_of(m: f32) -> usize {
    usize::from(m > 0.5)
}

/// One day's inputs of a batch: rows are agent x episode.
#[derive(Debug, Clone, Default)]
struct DayInputs {
    obs: Vec<usize>,
    agent: Vec<usize>,
    previous: Vec<usize>,
    message: Vec<f32>,
}

impl DayInputs {
    fn new(agents: usize, episodes: usize) -> Self {
        let rows = agents * episodes;
        Self {
            obs: vec![1; rows],
            agent: (0..rows).map(|r| r / episodes).collect(),
            previous: vec![0; rows],
            message: vec![EMPTY_MESSAGE; rows],
        }
    }

    fn input(&self, episodes: usize) -> RecurrentInput<'_> {
        RecurrentInput {
            obs: &self.obs,
            agent: &self.agent,
            previous: &self.previous,
            message: &self.message,
            group: episodes,
        }
    }

    /// Day `t`'s rows: who is in the room (from each episode's schedule, also
    /// once it has ended), what each did yesterday, and what the room agent
    /// hears (`incoming[b]`, from yesterday's room agent; none on day 1).
    fn set(&mut self, envs: &[SwitchRiddle], t: usize, incoming: Option<&[f32]>, previous: &[Vec<usize>]) {
        let episodes = envs.len();
        for (b, env) in envs.iter().enumerate() {
            let room = env.room_on(t);
            for (i, &code) in previous[b].iter().enumerate() {
                let r = i * episodes + b;
                self.obs[r] = usize::from(i != room);
                self.previous[r] = code;
            }
        }
        self.set_messages(envs, t, incoming);
    }

    /// Only the messages of day `t` (the target network's own).
    fn set_messages(&mut self, envs: &[SwitchRiddle], t: usize, incoming: Option<&[f32]>) {
        let episodes = envs.len();
        self.message.iter_mut().for_each(|m| *m = EMPTY_MESSAGE);
        if let Some(m) = incoming {
            for (b, env) in envs.iter().enumerate() {
                self.message[env.room_on(t) * episodes + b] = m[b];
            }
        }
    }
}

/// What one training iteration recorded for its loss.
#[derive(Debug, Default)]
struct Rollout {
    /// Days played (the longest episode's).
    days: usize,
    /// Each episode's last day index.
    last: Vec<usize>,
    /// The room agent per day and episode.
    room: Vec<Vec<usize>>,
    /// The action taken per day and row.
    action: Vec<Vec<usize>>,
    /// The shared reward per day and episode.
    reward: Vec<Vec<f32>>,
    /// The target's bootstrap value per day and row.
    value: Vec<Vec<f32>>,
    /// The message path's caches per day (the room agents' messages).
    messages: Vec<MessageCache>,
    /// RIAL's message per day and episode, as sent (empty for the others).
    sent: Vec<Vec<usize>>,
    /// Mean |logit| of the messages sent on live days.
    amplitude: f64,
    /// The batch's normalised return.
    normalised: f64,
}

/// A perturbation of one message logit (finite-difference tests).
#[derive(Debug, Clone, Copy)]
struct Nudge {
    day: usize,
    agent: usize,
    episode: usize,
    by: f32,
}

/// One run of DIAL on the Switch Riddle.
pub struct SwitchTrainer {
    setup: SwitchSetup,
    cfg: Checked<TrainConfig>,
    unit: DiscretizationUnit,
    seed: u64,
    iteration: usize,
    online: RecurrentNet,
    target: RecurrentNet,
    opt: Optimizer,
    grad: Vec<f32>,
    targets: TargetSchedule,
    rng: Rng,
    /// The target network's buffers, kept from one iteration to the next.
    target_play: Option<train::TargetPlay>,
    caches: Vec<StepCache>,
    scratch: RecurrentScratch,
    /// dL/d(logit) of each day's room agents at the last update (tests).
    d_logits: Vec<Vec<f32>>,
    /// The score-function method's running baseline (unused by the others).
    baseline: super::agent::RunningBaseline,
    /// Days of training batches played so far (each day: every row through
    /// the online and the target network, and back through the online one).
    days_played: usize,
}

impl std::fmt::Debug for SwitchTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SwitchTrainer")
            .field("setup", &self.setup)
            .field("unit", &self.unit.kind())
            .field("iteration", &self.iteration)
            .finish_non_exhaustive()
    }
}

/// Normalised score of summed rewards against summed oracle rewards:
/// their ratio, 1 if both are equal (both 0 included), 0 if the oracle's is 0.
pub fn normalised(reward: f64, oracle: f64) -> f64 {
    if reward == oracle {
        1.0
    } else if oracle == 0.0 {
        0.0
    } else {
        reward / oracle
    }
}

impl SwitchTrainer {
    /// A fresh trainer: the shared network initialised from `seed`, the target a copy.
    pub fn new(mut setup: SwitchSetup, cfg: Checked<TrainConfig>, kind: UnitKind, seed: u64) -> Result<Self> {
        setup.check()?;
        setup.check_config(&cfg)?;
        let unit = kind.build(cfg.unit_params())?;
        setup.channel = kind.channel(setup.channel);
        let spec = RecurrentSpec {
            observations: 2,
            agents: setup.agents,
            previous: PREVIOUS_CODES,
            hidden: cfg.a_hidden,
            layers: GRU_LAYERS,
            // Q(None), Q(Tell), and the message: one logit, or RIAL's two Q-values.
            outputs: 2 + rial::sender_width(&kind.build(cfg.unit_params())?, 1)?,
        };
        let online = RecurrentNet::new(spec, &mut rng_from_seed(derive_seed(seed, &["init"])))?;
        let rows = setup.agents * cfg.batch;
        Ok(Self {
            opt: Optimizer::with_params(cfg.optimizer, cfg.lr, online.n_params(), cfg.optimizer_params()),
            grad: online.zero_grad(),
            targets: TargetSchedule::new(cfg.target_update_every, cfg.target_tau),
            target_play: None,
            target: online.clone(),
            caches: Vec::new(),
            scratch: RecurrentScratch::new(&spec, rows),
            rng: rng_from_seed(derive_seed(seed, &["train"])),
            d_logits: Vec::new(),
            baseline: Default::default(),
            days_played: 0,
            online,
            setup,
            cfg,
            unit,
            seed,
            iteration: 0,
        })
    }

    /// The setup (with the unit's channel).
    pub fn setup(&self) -> &SwitchSetup {
        &self.setup
    }

    /// The online network.
    pub fn network(&self) -> &RecurrentNet {
        &self.online
    }

    /// Iterations trained.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Days of training batches played so far (a batch stops once all its
    /// episodes have ended).
    pub fn days_played(&self) -> usize {
        self.days_played
    }

    /// Multiply-add FLOPs (2 per MAC) of the dense products of one training
    /// day of a batch: the online and the target forward, and the online
    /// backward (the weights' and the inputs' gradients, twice the forward).
    pub fn flops_per_day(&self) -> f64 {
        let rows = self.setup.agents * self.cfg.batch;
        2.0 * 4.0 * self.online.step_macs(rows) as f64
    }

    /// One training iteration: a batch of episodes, its loss and one update.
    /// Returns (loss, amplitude, normalised training return).
    pub fn train_step(&mut self) -> Result<(f64, f64, f64)> {
        super::agent::schedule_unit(&mut self.unit, &self.cfg, self.iteration);
        self.iteration += 1;
        let mut rng = std::mem::replace(&mut self.rng, rng_from_seed(0));
        let out = self.loss_and_gradient(&mut rng, None);
        self.rng = rng;
        let (loss, roll) = out?;
        let clip = (self.cfg.clip, self.cfg.grad_clip);
        update(
            &mut self.opt,
            &mut self.online.params,
            &mut self.grad,
            clip,
            self.cfg.weight_decay,
        );
        // The schedule counts iterations here (DIAL copies every 100 of them).
        match self.targets.after_update(self.iteration) {
            TargetUpdate::Keep => {}
            TargetUpdate::Soft(tau) => soft_update(&mut self.target.params, &self.online.params, tau),
            TargetUpdate::Copy => self.target.copy_from(&self.online),
        }
        Ok((loss, roll.amplitude, roll.normalised))
    }

    /// Plays one training batch with `rng` and leaves the gradient of its TD
    /// loss in `self.grad`; returns the loss and what was played.
    fn loss_and_gradient(&mut self, rng: &mut Rng, nudge: Option<Nudge>) -> Result<(f64, Rollout)> {
        let roll = self.rollout(rng, nudge)?;
        self.days_played += roll.days;
        let loss = self.backward(&roll);
        Ok((loss, roll))
    }
}

/// DIAL's training for the Switch Riddle (the DIAL authors' code): RMSProp
/// lr 5e-4, epsilon 0.05 throughout, gamma 1, hidden 128, every gradient
/// component clamped to +-10, the target copied every 100 iterations. In the
/// rllib regime nothing changes here (the task refuses that regime).
pub fn dial_switch_defaults(c: &mut TrainConfig) {
    if c.regime != Regime::Dial {
        return;
    }
    c.optimizer = OptimizerKind::Rmsprop;
    c.lr = 5e-4;
    c.eps_start = 0.05;
    c.eps_end = 0.05;
    c.eps_decay = 0;
    c.gamma = 1.0;
    c.a_hidden = 128;
    c.grad_clip = 10.0;
    c.clip = ClipMode::Value;
    c.target_update_every = 100;
    c.batch = 32;
}

mod play;
mod protocol;
mod train;

pub use play::{SavedSwitchRun, SwitchPlayed};
pub use protocol::{agreement, decisions, Agreement, Decision};

#[cfg(test)]
mod tests;
