//! DIAL on the Matrix game: one-step episodes, all agents identical with shared
//! parameters, no bootstrapping (the Q-target is the team reward itself).

use ndarray::{Array2, ArrayView2};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::communication::channel::Channel;
use crate::communication::message::{message_index, MAX_BITS};
use crate::communication::metrics::CommMetrics;
use crate::communication::units::{DiscretizationUnit, Estimator, UnitKind, UnitMode};
use crate::environments::MatrixGame;
use crate::error::{DiscoError, Result};
use crate::learning::config::{Checked, TrainConfig};
use crate::learning::dqn::{Regime, ReplaySampler};
use crate::learning::saved::{check_tag, TaskKind, SAVED_FORMAT};
use crate::learning::task::{Evaluation, Protocol, Task, TrainWindow, Trainer};
use crate::networks::{fit, InputSpec, Net, NetCache, NetSpec, Obs, ObsRef};

use super::agent::{
    amplitude, greedy, score_backward_in, send_backward_in, send_train, send_train_in, Learner, MessageCache,
    RunningBaseline,
};
use super::rial::Pick;
use crate::rng::{derive_seed, rng_from_seed, Rng};

mod probe;

/// The environment and message side of a Matrix experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MatrixSetup {
    /// N, the number of agents.
    pub agents: usize,
    /// M, the numbers an agent can get.
    pub numbers: usize,
    /// Bits per message.
    pub bits: usize,
    /// The channel between senders and receivers (also used in evaluation).
    pub channel: Channel,
}

impl MatrixSetup {
    /// Validates the setup: N >= 2, M >= 2, 1 <= bits <= 16, 2^bits >= M, a valid channel.
    pub fn check(&self) -> Result<()> {
        MatrixGame::check(self.agents, self.numbers)?;
        if self.bits == 0 || self.bits > MAX_BITS {
            return Err(DiscoError::invalid(
                "bits",
                self.bits,
                format!("must be in 1..={MAX_BITS}"),
            ));
        }
        if (1usize << self.bits) < self.numbers {
            return Err(DiscoError::invalid(
                "bits",
                self.bits,
                format!(
                    "{} bits give {} messages, fewer than the {} numbers to tell apart",
                    self.bits,
                    1usize << self.bits,
                    self.numbers
                ),
            ));
        }
        self.channel.check(self.bits)
    }

    /// Width of a receiver's message input: the other N - 1 agents' bits.
    pub fn received_width(&self) -> usize {
        (self.agents - 1) * self.bits
    }
}

/// The raw outcome of greedy evaluation episodes: what [`MatrixTrainer::play`]
/// returns, from which the evaluation and the protocol counts are read.
#[derive(Debug, Clone)]
pub struct Played {
    /// Mean episode return (number of right answers).
    pub mean_return: f64,
    /// Mean |x| over all bits of all messages sent.
    pub amplitude: f64,
    /// The numbers, one per (episode, agent) row.
    pub numbers: Vec<usize>,
    /// The messages sent, one row per (episode, agent), bits as 0/1.
    pub sent: Array2<f32>,
    /// The messages received, one row per (episode, receiver): its N - 1 slots.
    pub received: Array2<f32>,
    /// The greedy answers, one per (episode, agent) row.
    pub actions: Vec<usize>,
}

impl Played {
    /// The sent bits of the first `episodes` episodes (rows: episode x agent).
    pub fn messages(&self, episodes: usize, agents: usize) -> Array2<u8> {
        let keep = (episodes * agents).min(self.sent.nrows());
        Array2::from_shape_fn((keep, self.sent.ncols()), |(r, b)| u8::from(self.sent[[r, b]] > 0.5))
    }

    /// counts\[number\]\[message\] as sent and as received (after the channel).
    pub fn codes(&self, numbers: usize, agents: usize) -> (Array2<u64>, Array2<u64>) {
        let bits = self.sent.ncols();
        let mut s = Array2::zeros((numbers, 1 << bits));
        for (r, row) in self.sent.rows().into_iter().enumerate() {
            s[[self.numbers[r], message_index(row.as_slice().expect("row-major"))]] += 1;
        }
        let table = receive_table(self.numbers.len() / agents, agents);
        let mut rc = Array2::zeros((numbers, 1 << bits));
        for (r, srcs) in table.chunks_exact(agents - 1).enumerate() {
            let row = self.received.row(r);
            let row = row.as_slice().expect("row-major");
            for (slot, &src) in srcs.iter().enumerate() {
                rc[[self.numbers[src], message_index(&row[slot * bits..(slot + 1) * bits])]] += 1;
            }
        }
        (s, rc)
    }
}

/// DIAL for the Matrix game, one run.
#[derive(Debug)]
pub struct MatrixTrainer {
    setup: MatrixSetup,
    cfg: Checked<TrainConfig>,
    seed: u64,
    unit: DiscretizationUnit,
    /// The shared C-Net (number -> one logit per bit).
    pub c: Learner,
    /// The shared A-Net (number + received messages -> Q(same), Q(different)).
    pub a: Learner,
    rng: Rng,
    iteration: usize,
    /// For receiving row r and slot s: the sending row.
    recv_src: Vec<usize>,
    /// The rllib regime's replay of whole (one-step) episodes.
    replay: Option<EpisodeReplay>,
    /// The training pass's buffers, reused between iterations.
    work: MatrixWork,
    /// The score-function method's running baseline (unused by the others).
    pub(crate) baseline: RunningBaseline,
}

/// What one training pass writes, kept so that an iteration allocates nothing
/// once the batch size is fixed: both networks' caches, the message path, dL/dQ,
/// the actions and the batch's numbers.
#[derive(Debug, Default)]
struct MatrixWork {
    c: NetCache,
    a: NetCache,
    msg: MessageCache,
    dq: Array2<f32>,
    actions: Vec<usize>,
    numbers: Vec<usize>,
    /// Each row's weighted TD loss at the second draw (the score-function method's L).
    row_loss: Vec<f32>,
    /// The score-function method's second draw: its message path, the
    /// A-Net's cache and a dL/dQ buffer.
    score_msg: MessageCache,
    score_a: NetCache,
    score_dq: Array2<f32>,
    /// Each sender row's (L - b) / rows (the score-function method).
    sender_weights: Vec<f32>,
}

/// The rllib regime's replay buffer: one slot per sampled episode (a joint
/// step of all N agents: their numbers and actions; the reward follows from
/// them). Messages are not stored: an update recomputes them from the numbers,
/// with fresh unit noise, so the receivers' loss still reaches the senders.
#[derive(Debug)]
struct EpisodeReplay {
    agents: usize,
    cap: usize,
    next: usize,
    len: usize,
    numbers: Vec<usize>,
    actions: Vec<usize>,
    /// RIAL's messages as sent, one per (slot, agent) (empty for the others).
    messages: Vec<usize>,
    sampler: ReplaySampler,
    /// Environment timesteps (episodes) sampled so far.
    timesteps: usize,
}

impl EpisodeReplay {
    fn new(agents: usize, cfg: &TrainConfig, rial: bool) -> Self {
        Self {
            agents,
            cap: cfg.replay,
            next: 0,
            len: 0,
            numbers: vec![0; cfg.replay * agents],
            actions: vec![0; cfg.replay * agents],
            messages: if rial { vec![0; cfg.replay * agents] } else { Vec::new() },
            sampler: ReplaySampler::new(cfg.replay, cfg.prioritized_alpha, cfg.prioritized_beta),
            timesteps: 0,
        }
    }

    fn push(&mut self, numbers: &[usize], actions: &[usize], messages: &[usize]) {
        let n = self.agents;
        let i = self.next;
        self.numbers[i * n..(i + 1) * n].copy_from_slice(numbers);
        self.actions[i * n..(i + 1) * n].copy_from_slice(actions);
        if !self.messages.is_empty() {
            self.messages[i * n..(i + 1) * n].copy_from_slice(messages);
        }
        self.sampler.stored(i);
        self.next = (self.next + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// The numbers, actions and (RIAL's) messages of the given slots, episode after episode.
    fn gather(&self, slots: &[usize]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
        let n = self.agents;
        let mut numbers = Vec::with_capacity(slots.len() * n);
        let mut actions = Vec::with_capacity(slots.len() * n);
        let mut messages = Vec::new();
        for &s in slots {
            numbers.extend_from_slice(&self.numbers[s * n..(s + 1) * n]);
            actions.extend_from_slice(&self.actions[s * n..(s + 1) * n]);
            if !self.messages.is_empty() {
                messages.extend_from_slice(&self.messages[s * n..(s + 1) * n]);
            }
        }
        (numbers, actions, messages)
    }
}

/// How the actions of a forward-backward batch are chosen.
enum Act<'a> {
    /// Epsilon-greedy on the batch's own Q-values (the dial regime).
    Explore(f32),
    /// As stored in the replay buffer, each episode's loss weighted (importance weights).
    Replayed {
        actions: &'a [usize],
        weights: &'a [f32],
        /// RIAL's messages as sent (empty for the others, whose messages are recomputed).
        messages: &'a [usize],
    },
}

/// What one training iteration measured.
#[derive(Debug, Clone, Copy)]
pub struct IterStats {
    /// Mean TD loss of its (last) update: `None` while a replay buffer fills.
    pub loss: Option<f64>,
    /// Mean |x| of that update's messages.
    pub amplitude: f64,
    /// Mean team return of the episodes it sampled (with exploration).
    pub mean_return: f64,
}

/// What one forward-backward pass measured: its statistics and, per episode,
/// the mean |TD error| over its agents (the replayed episodes' new priorities).
struct Pass {
    stats: IterStats,
    td_abs: Vec<f64>,
    /// The score-function method's mean sender loss L (its baseline's input).
    sender_loss: Option<f64>,
}

/// Builds, for `episodes` episodes of `n` agents, the sending row of each
/// (receiving row, slot): slot s of agent i is agent s if s < i, else s + 1.
fn receive_table(episodes: usize, n: usize) -> Vec<usize> {
    let mut t = Vec::with_capacity(episodes * n * (n - 1));
    for b in 0..episodes {
        for i in 0..n {
            for s in 0..n - 1 {
                let j = if s < i { s } else { s + 1 };
                t.push(b * n + j);
            }
        }
    }
    t
}

/// Copies each receiver's incoming messages into one row: rows x (N-1)*bits.
fn gather_received(m: ArrayView2<f32>, table: &[usize], slots: usize) -> Array2<f32> {
    let mut r = Array2::zeros((0, 0));
    gather_received_into(m, table, slots, &mut r);
    r
}

/// [`gather_received`] into a reused array (every element is written).
fn gather_received_into(m: ArrayView2<f32>, table: &[usize], slots: usize, r: &mut Array2<f32>) {
    let bits = m.ncols();
    let m = m.as_standard_layout();
    let src = m.as_slice().expect("standard layout");
    let r = fit(r, table.len() / slots, slots * bits);
    // One chunk of `bits` per (receiving row, slot), in the table's order.
    for (out, &from) in r.as_slice_mut().expect("row-major").chunks_exact_mut(bits).zip(table) {
        out.copy_from_slice(&src[from * bits..(from + 1) * bits]);
    }
}

/// The adjoint of [`gather_received`]: sums each copy's gradient into its sender's row.
#[cfg(test)]
fn scatter_received(d: ArrayView2<f32>, table: &[usize], slots: usize, senders: usize, bits: usize) -> Array2<f32> {
    let mut dm = Array2::zeros((0, 0));
    scatter_received_into(d, table, (slots, senders, bits), &mut dm);
    dm
}

/// [`scatter_received`] into a reused array.
fn scatter_received_into(
    d: ArrayView2<f32>,
    table: &[usize],
    (slots, senders, bits): (usize, usize, usize),
    dm: &mut Array2<f32>,
) {
    debug_assert_eq!(d.ncols(), slots * bits);
    let d = d.as_standard_layout();
    let dm = fit(dm, senders, bits);
    dm.fill(0.0);
    let out = dm.as_slice_mut().expect("row-major");
    for (chunk, &to) in d.as_slice().expect("standard layout").chunks_exact(bits).zip(table) {
        for (o, &v) in out[to * bits..(to + 1) * bits].iter_mut().zip(chunk) {
            *o += v;
        }
    }
}

/// The senders' training-mode messages from `x` through the unit and the
/// channel to every receiver's slot (`table`, `slots` per row), in `msg`'s
/// buffers, and the A-Net's Q-values on them, in `a_cache`.
fn hear_in<'c>(
    (unit, channel, table, slots): (&DiscretizationUnit, &Channel, &[usize], usize),
    a_net: &Net,
    (numbers, x): (&[usize], ArrayView2<f32>),
    rng: &mut Rng,
    (msg, a_cache): (&mut MessageCache, &'c mut NetCache),
) -> &'c Array2<f32> {
    let bits = x.ncols();
    let route = |m: ArrayView2<f32>, out: &mut Array2<f32>| gather_received_into(m, table, slots, out);
    let received = send_train_in(unit, channel, x, bits, route, rng, msg);
    a_net.forward_in(ObsRef::Index(numbers), Some(received.view()), a_cache)
}

/// Epsilon-greedy actions of every row of `q`, pushed onto `actions`: with
/// probability `eps` a uniform one of the two, else the greedy one.
fn explore_into(q: ArrayView2<f32>, eps: f32, rng: &mut Rng, actions: &mut Vec<usize>) {
    for r in 0..q.nrows() {
        actions.push(if rng.random::<f32>() < eps {
            rng.random_range(0..2)
        } else {
            greedy(q, r)
        });
    }
}

/// The TD loss of one batch of one-step episodes against the team reward (no
/// bootstrap), each episode weighted (importance weights; 1 without).
struct TeamTd {
    /// The summed weighted loss.
    loss: f64,
    /// The summed team return.
    total_return: f64,
    /// Per episode, the mean |TD error| over its agents.
    td_abs: Vec<f64>,
}

fn team_td(
    kind: crate::learning::dqn::LossKind,
    n: usize,
    numbers: &[usize],
    actions: &[usize],
    weights: Option<&[f32]>,
    q: ArrayView2<f32>,
    (dq, mut row_loss): (&mut Array2<f32>, Option<&mut Vec<f32>>),
) -> TeamTd {
    if let Some(l) = row_loss.as_deref_mut() {
        l.clear();
    }
    let rows = numbers.len();
    let mut rewards = vec![0.0f32; n];
    // dL/dQ, nonzero at the actions taken.
    let dq = fit(dq, rows, 2);
    dq.fill(0.0);
    let mut out = TeamTd {
        loss: 0.0,
        total_return: 0.0,
        td_abs: Vec::with_capacity(rows / n),
    };
    let scale = 1.0 / rows as f32;
    for b in 0..rows / n {
        let range = b * n..(b + 1) * n;
        MatrixGame::rewards_into(&numbers[range.clone()], &actions[range.clone()], &mut rewards);
        let team: f32 = rewards.iter().sum();
        out.total_return += f64::from(team);
        let w = weights.map_or(1.0, |w| w[b]);
        let mut abs = 0.0f64;
        for r in range {
            // The team reward is the target: one-step episodes do not bootstrap.
            let err = q[[r, actions[r]]] - team;
            let (l, g) = kind.value_and_grad(err);
            out.loss += f64::from(w * l);
            if let Some(losses) = row_loss.as_deref_mut() {
                losses.push(w * l);
            }
            dq[[r, actions[r]]] = w * g * scale;
            abs += f64::from(err.abs());
        }
        out.td_abs.push(abs / n as f64);
    }
    out
}

impl MatrixTrainer {
    /// A fresh trainer: networks initialised from `seed`, and the unit of `kind`.
    pub fn new(mut setup: MatrixSetup, cfg: Checked<TrainConfig>, kind: UnitKind, seed: u64) -> Result<Self> {
        setup.check()?;
        let unit = kind.build(cfg.unit_params())?;
        if cfg.regime == Regime::Dial && cfg.prioritized_alpha > 0.0 {
            return Err(DiscoError::invalid(
                "prioritized-alpha",
                cfg.prioritized_alpha,
                "the dial regime trains the Matrix games on fresh episodes, without a replay buffer to prioritize (use --regime rllib)",
            ));
        }
        // The no-communication baseline cuts whatever channel the experiment has.
        setup.channel = kind.channel(setup.channel);
        let mut init_rng = rng_from_seed(derive_seed(seed, &["init"]));
        let c = Learner::new(
            NetSpec {
                input: InputSpec::OneHot(setup.numbers),
                msg_in: 0,
                hidden: cfg.model.hidden(vec![cfg.c_hidden]),
                out: super::rial::sender_width(&unit, setup.bits)?,
                dueling: 0,
                model: cfg.model,
            },
            &cfg,
            &mut init_rng,
        )?;
        let a = Learner::new(
            NetSpec {
                input: InputSpec::OneHot(setup.numbers),
                msg_in: setup.received_width(),
                hidden: cfg.model.hidden(vec![cfg.a_hidden, cfg.a_hidden]),
                out: 2,
                dueling: cfg.dueling,
                model: cfg.model,
            },
            &cfg,
            &mut init_rng,
        )?;
        Ok(Self {
            replay: (cfg.regime == Regime::Rllib)
                .then(|| EpisodeReplay::new(setup.agents, &cfg, super::rial::is_rial(kind))),
            work: MatrixWork::default(),
            baseline: RunningBaseline::default(),
            recv_src: receive_table(cfg.batch, setup.agents),
            rng: rng_from_seed(derive_seed(seed, &["train"])),
            setup,
            cfg,
            seed,
            unit,
            c,
            a,
            iteration: 0,
        })
    }

    /// The setup.
    pub fn setup(&self) -> &MatrixSetup {
        &self.setup
    }

    /// Iterations done.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Forward and backward of one batch at given numbers, the actions chosen
    /// by `act`. Returns the loss and leaves the gradients in `c.grad` /
    /// `a.grad`. Used by the training steps and the gradient tests.
    fn forward_backward(&mut self, numbers: &[usize], act: Act) -> Pass {
        if self.unit.discretizer().estimator() == Estimator::QLearning {
            return self.rial_forward_backward(numbers, act);
        }
        let n = self.setup.agents;
        let bits = self.setup.bits;
        let rows = numbers.len();
        let episodes = rows / n;
        let slots = n - 1;

        if self.recv_src.len() != rows * slots {
            self.recv_src = receive_table(episodes, n);
        }
        let MatrixWork {
            c: c_cache,
            a: a_cache,
            msg,
            dq,
            actions,
            row_loss,
            sender_weights,
            score_msg,
            score_a,
            score_dq,
            ..
        } = &mut self.work;
        let score = self.unit.discretizer().estimator() == Estimator::ScoreFunction;
        let x = self.c.net.forward_in(ObsRef::Index(numbers), None, c_cache);
        let amp = amplitude(x);
        let table = &self.recv_src;
        let path = (&self.unit, &self.setup.channel, table.as_slice(), slots);
        let q = hear_in(path, &self.a.net, (numbers, x.view()), &mut self.rng, (msg, a_cache));

        actions.clear();
        let weights = match act {
            Act::Explore(eps) => {
                explore_into(q.view(), eps, &mut self.rng, actions);
                None
            }
            Act::Replayed {
                actions: taken,
                weights,
                ..
            } => {
                actions.extend_from_slice(taken);
                Some(weights)
            }
        };
        let td = team_td(self.cfg.loss, n, numbers, actions, weights, q.view(), (dq, None));
        self.a.zero_grad();
        self.c.zero_grad();
        let d_received = self.a.net.backward_in(a_cache, dq.view(), &mut self.a.grad, !score);
        let mut sender_loss = None;
        let dx = if score {
            // L at a second, independent draw of the same senders' messages,
            // heard with this pass's actions and targets held: the objective
            // the pathwise units' gradients and the probe take (the first
            // draw chose the actions, so its own loss would also reward
            // changing them).
            let q = hear_in(
                path,
                &self.a.net,
                (numbers, x.view()),
                &mut self.rng,
                (score_msg, score_a),
            );
            let held = (score_dq, Some(&mut *row_loss));
            team_td(self.cfg.loss, n, numbers, actions, weights, q.view(), held);
            // Each sender's L: the losses of its receivers, the episode's other
            // agents (none through a cut channel: nobody heard it).
            let b = self.baseline.get(self.cfg.reinforce_baseline);
            let heard = self.setup.channel != Channel::Cut;
            let scale = if heard { 1.0 / rows as f32 } else { 0.0 };
            sender_weights.clear();
            let mut total = 0.0f64;
            for ep in row_loss.chunks_exact(n) {
                let all: f32 = ep.iter().sum();
                for &own in ep {
                    let l = f64::from(all - own);
                    total += l;
                    sender_weights.push((l - b) as f32 * scale);
                }
            }
            sender_loss = Some(total / rows as f64);
            score_backward_in(score_msg, x.view(), sender_weights, (self.cfg.entropy_coef, scale))
        } else {
            let d_received = d_received.expect("the A-Net has a message input");
            send_backward_in(&self.unit, &self.setup.channel, msg, d_received.view(), |d, out| {
                scatter_received_into(d, table, (slots, rows, bits), out)
            })
        };
        self.c.net.backward_in(c_cache, dx.view(), &mut self.c.grad, false);

        Pass {
            stats: IterStats {
                loss: Some(td.loss / rows as f64),
                amplitude: amp,
                mean_return: td.total_return / episodes as f64,
            },
            td_abs: td.td_abs,
            sender_loss,
        }
    }

    /// RIAL's pass ([`super::rial`]): the C-Net's message Q-values choose each
    /// sender's message epsilon-greedily (or as replayed), the receivers hear
    /// the hard messages through the channel and learn their actions as every
    /// method's do, and each sender's Q-value of the message it sent is
    /// regressed on its episode's team reward, the target its actions have.
    /// No gradient crosses the channel: the A-Net's backward stops at its input.
    fn rial_forward_backward(&mut self, numbers: &[usize], act: Act) -> Pass {
        let (n, bits) = (self.setup.agents, self.setup.bits);
        let (rows, slots) = (numbers.len(), n - 1);
        if self.recv_src.len() != rows * slots {
            self.recv_src = receive_table(rows / n, n);
        }
        let MatrixWork {
            c: c_cache,
            a: a_cache,
            msg,
            dq,
            actions,
            score_dq: dq_m,
            ..
        } = &mut self.work;
        let qm = self.c.net.forward_in(ObsRef::Index(numbers), None, c_cache);
        let amp = amplitude(&super::rial::bit_gaps(qm.view(), bits));
        let (pick, weights) = match act {
            Act::Explore(eps) => (Pick::Explore(eps), None),
            Act::Replayed { weights, messages, .. } => (Pick::Given(messages), Some(weights)),
        };
        let table = &self.recv_src;
        let route = |m: ArrayView2<f32>, out: &mut Array2<f32>| gather_received_into(m, table, slots, out);
        let channel = &self.setup.channel;
        let (chosen, received) = super::rial::send_in(channel, (qm.view(), bits), pick, route, &mut self.rng, msg);
        let q = self
            .a
            .net
            .forward_in(ObsRef::Index(numbers), Some(received.view()), a_cache);
        actions.clear();
        match act {
            Act::Explore(eps) => explore_into(q.view(), eps, &mut self.rng, actions),
            Act::Replayed { actions: taken, .. } => actions.extend_from_slice(taken),
        }
        let td = team_td(self.cfg.loss, n, numbers, actions, weights, q.view(), (dq, None));
        // The message Q-values' TD loss: the team reward is the target of the
        // message as of the action (one-step episodes do not bootstrap).
        let dq_m = fit(dq_m, rows, qm.ncols());
        dq_m.fill(0.0);
        let scale = 1.0 / rows as f32;
        let mut rewards = vec![0.0f32; n];
        for b in 0..rows / n {
            let range = b * n..(b + 1) * n;
            MatrixGame::rewards_into(&numbers[range.clone()], &actions[range.clone()], &mut rewards);
            let team: f32 = rewards.iter().sum();
            let w = weights.map_or(1.0, |w| w[b]);
            for r in range {
                let (_, g) = self.cfg.loss.value_and_grad(qm[[r, chosen[r]]] - team);
                dq_m[[r, chosen[r]]] = w * g * scale;
            }
        }
        self.a.zero_grad();
        self.c.zero_grad();
        self.a.net.backward_in(a_cache, dq.view(), &mut self.a.grad, false);
        self.c.net.backward_in(c_cache, dq_m.view(), &mut self.c.grad, false);
        Pass {
            stats: IterStats {
                loss: Some(td.loss / rows as f64),
                amplitude: amp,
                mean_return: td.total_return / (rows / n) as f64,
            },
            td_abs: td.td_abs,
            sender_loss: None,
        }
    }

    /// Folds a pass's mean sender loss into the score-function baseline.
    fn update_baseline(&mut self, pass: &Pass) {
        if let Some(l) = pass.sender_loss {
            self.baseline.update(l, self.cfg.reinforce_baseline_rate);
        }
    }

    /// One training iteration of the configured regime.
    pub fn train_step(&mut self) -> IterStats {
        super::agent::schedule_unit(&mut self.unit, &self.cfg, self.iteration);
        let stats = match self.cfg.regime {
            Regime::Dial => self.dial_step(),
            Regime::Rllib => self.rllib_step(),
        };
        self.iteration += 1;
        stats
    }

    /// The dial regime's iteration: a fresh batch of episodes, one gradient
    /// step on both nets (on every `update_every`-th iteration; the others
    /// play their batch the same way and discard its gradient).
    fn dial_step(&mut self) -> IterStats {
        let n = self.setup.agents;
        let mut numbers = std::mem::take(&mut self.work.numbers);
        numbers.resize(self.cfg.batch * n, 0);
        for ep in numbers.chunks_exact_mut(n) {
            MatrixGame::sample_into(n, self.setup.numbers, &mut self.rng, ep);
        }
        let eps = self.cfg.epsilon(self.iteration);
        let pass = self.forward_backward(&numbers, Act::Explore(eps));
        let stats = pass.stats;
        self.work.numbers = numbers;
        if self.cfg.updates_at(self.iteration) {
            self.update_baseline(&pass);
            self.a.step(self.cfg.grad_clip);
            self.c.step(self.cfg.grad_clip);
        }
        stats
    }

    /// The rllib regime's iteration: `timesteps_per_iteration` episodes (one
    /// timestep each) sampled in rollout fragments with exploration and
    /// training-mode messages, each fragment stored and followed, once
    /// `learning_starts` episodes are stored, by one update on `batch`
    /// prioritized replayed episodes. The returns reported are those sampled.
    fn rllib_step(&mut self) -> IterStats {
        let n = self.setup.agents;
        let (per_iteration, fragment) = (self.cfg.timesteps_per_iteration, self.cfg.rollout_fragment);
        let mut last = None;
        let (mut sampled, mut sampled_return) = (0, 0.0f64);
        while sampled < per_iteration {
            let k = fragment.min(per_iteration - sampled);
            let mut numbers = vec![0usize; k * n];
            for ep in numbers.chunks_exact_mut(n) {
                MatrixGame::sample_into(n, self.setup.numbers, &mut self.rng, ep);
            }
            let replay = self.replay.as_ref().expect("the rllib regime has a replay buffer");
            let eps = self.cfg.epsilon(replay.timesteps);
            let (actions, messages, team) = self.act(&numbers, eps);
            sampled_return += team;
            let replay = self.replay.as_mut().expect("the rllib regime has a replay buffer");
            for (e, (ns, acts)) in numbers.chunks_exact(n).zip(actions.chunks_exact(n)).enumerate() {
                replay.push(ns, acts, messages.get(e * n..(e + 1) * n).unwrap_or(&[]));
            }
            replay.timesteps += k;
            sampled += k;
            if replay.len >= self.cfg.learning_starts.max(self.cfg.batch) {
                let (slots, weights) = replay.sampler.sample(replay.len, self.cfg.batch, &mut self.rng);
                let (numbers, actions, messages) = replay.gather(&slots);
                let pass = self.forward_backward(
                    &numbers,
                    Act::Replayed {
                        actions: &actions,
                        weights: &weights,
                        messages: &messages,
                    },
                );
                self.update_baseline(&pass);
                self.a.step(self.cfg.grad_clip);
                self.c.step(self.cfg.grad_clip);
                let replay = self.replay.as_mut().expect("the rllib regime has a replay buffer");
                replay.sampler.update(&slots, &pass.td_abs);
                last = Some(pass.stats);
            }
        }
        let (loss, amplitude) = last.map_or((None, 0.0), |s| (s.loss, s.amplitude));
        IterStats {
            loss,
            amplitude,
            mean_return: sampled_return / per_iteration as f64,
        }
    }

    /// Epsilon-greedy actions of a batch of episodes with training-mode
    /// messages (no gradient; RIAL's epsilon-greedy too); returns the actions,
    /// RIAL's messages (empty for the others) and the summed team return.
    fn act(&mut self, numbers: &[usize], eps: f32) -> (Vec<usize>, Vec<usize>, f64) {
        let n = self.setup.agents;
        let episodes = numbers.len() / n;
        let x = self.c.net.predict(Obs::Index(numbers.to_vec()), None);
        let table = receive_table(episodes, n);
        let route = |m: ArrayView2<f32>, out: &mut Array2<f32>| *out = gather_received(m, &table, n - 1);
        let (messages, received) = if self.unit.discretizer().estimator() == Estimator::QLearning {
            let mut cache = MessageCache::default();
            let (chosen, received) = super::rial::send_in(
                &self.setup.channel,
                (x.view(), self.setup.bits),
                Pick::Explore(eps),
                route,
                &mut self.rng,
                &mut cache,
            );
            (chosen, received.clone())
        } else {
            let (received, _) = send_train(
                &self.unit,
                &self.setup.channel,
                x.view(),
                self.setup.bits,
                |m| gather_received(m, &table, n - 1),
                &mut self.rng,
            );
            (Vec::new(), received)
        };
        let q = self.a.net.predict(Obs::Index(numbers.to_vec()), Some(received));
        let mut actions = Vec::with_capacity(numbers.len());
        explore_into(q.view(), eps, &mut self.rng, &mut actions);
        let mut rewards = vec![0.0f32; n];
        let mut total = 0.0f64;
        for (ns, acts) in numbers.chunks_exact(n).zip(actions.chunks_exact(n)) {
            MatrixGame::rewards_into(ns, acts, &mut rewards);
            total += f64::from(rewards.iter().sum::<f32>());
        }
        (actions, messages, total)
    }

    /// The senders' logits at `obs` as the unit reads them (RIAL's: its
    /// message Q-values' per-bit gaps, [`super::rial::message_logits`]).
    pub fn logits(&self, obs: Obs) -> Array2<f32> {
        super::rial::message_logits(&self.unit, self.c.net.predict(obs, None), self.setup.bits)
    }

    /// Greedy episodes with the units in evaluation mode and the same channel.
    pub fn play(&self, episodes: usize, rng: &mut Rng) -> Played {
        self.play_mode(episodes, rng, UnitMode::Eval)
    }

    /// Greedy episodes with the units in `mode` and the same channel.
    pub fn play_mode(&self, episodes: usize, rng: &mut Rng, mode: UnitMode) -> Played {
        let n = self.setup.agents;
        let bits = self.setup.bits;
        let rows = episodes * n;
        let mut numbers = vec![0usize; rows];
        for ep in numbers.chunks_exact_mut(n) {
            MatrixGame::sample_into(n, self.setup.numbers, rng, ep);
        }
        let x = self.logits(Obs::Index(numbers.clone()));
        let amp = amplitude(&x);
        let m = self.unit.forward_mode(mode, x.view(), rng);
        let table = receive_table(episodes, n);
        let sent = gather_received(m.view(), &table, n - 1);
        let (received, _) = self.setup.channel.forward(sent.view(), bits, rng);
        let q = self.a.net.predict(Obs::Index(numbers.clone()), Some(received.clone()));
        let mut rewards = vec![0.0f32; n];
        let mut total = 0.0f64;
        let actions: Vec<usize> = (0..rows).map(|r| greedy(q.view(), r)).collect();
        for b in 0..episodes {
            let range = b * n..(b + 1) * n;
            MatrixGame::rewards_into(&numbers[range.clone()], &actions[range], &mut rewards);
            total += f64::from(rewards.iter().sum::<f32>());
        }
        Played {
            mean_return: total / episodes as f64,
            amplitude: amp,
            numbers,
            sent: m,
            received,
            actions,
        }
    }

    /// The communication metrics of the current networks, units in evaluation mode
    /// ([`CommMetrics`]): every number is sent `metric_draws` times (numbers are
    /// uniform, so these counts are the protocol's joint distribution) for H(m) and
    /// I(number; m); for the causal influence, in each of `metric_contexts` fresh
    /// episodes agent 1's message to agent 0 is set to the message sent for each
    /// number in turn (its first draw: a sample of the speaker's marginal p(m)),
    /// passed through the channel, and agent 0's greedy action read off.
    pub fn measure_comm(&self, rng: &mut Rng) -> CommMetrics {
        let (n, bits, numbers) = (self.setup.agents, self.setup.bits, self.setup.numbers);
        let draws = self.cfg.metric_draws;
        let obs: Vec<usize> = (0..numbers).flat_map(|v| std::iter::repeat_n(v, draws)).collect();
        let x = self.logits(Obs::Index(obs.clone()));
        let msgs = self.unit.forward_eval(x.view(), rng);
        let mut joint = Array2::zeros((numbers, 1 << bits));
        for (r, &v) in obs.iter().enumerate() {
            joint[[v, message_index(msgs.row(r).as_slice().expect("row-major"))]] += 1;
        }

        let contexts = self.cfg.metric_contexts;
        let mut ctx_numbers = vec![0usize; contexts * n];
        for ep in ctx_numbers.chunks_exact_mut(n) {
            MatrixGame::sample_into(n, numbers, rng, ep);
        }
        let xc = self.logits(Obs::Index(ctx_numbers.clone()));
        let mc = self.unit.forward_eval(xc.view(), rng);
        let sent = gather_received(mc.view(), &receive_table(contexts, n), n - 1);
        // One row per (context, intervention sample): agent 0's input, slot 0 (agent 1) replaced.
        let mut intervened = Array2::zeros((contexts * numbers, sent.ncols()));
        let mut receivers = Vec::with_capacity(contexts * numbers);
        for b in 0..contexts {
            for v in 0..numbers {
                let mut row = intervened.row_mut(b * numbers + v);
                row.assign(&sent.row(b * n));
                row.slice_mut(ndarray::s![..bits]).assign(&msgs.row(v * draws));
                receivers.push(ctx_numbers[b * n]);
            }
        }
        let (received, _) = self.setup.channel.forward(intervened.view(), bits, rng);
        let q = self.a.net.predict(Obs::Index(receivers), Some(received));
        let actions: Vec<Vec<usize>> = (0..contexts)
            .map(|b| (0..numbers).map(|v| greedy(q.view(), b * numbers + v)).collect())
            .collect();
        CommMetrics::from_counts_and_actions(&joint, &actions, 2)
    }

    /// The C-Net's parameter gradient of the receivers' loss on a fixed batch, with
    /// exploration off (for the inter-agent gradient tests). Returns (loss, gradient).
    pub fn c_net_gradient(&mut self, numbers: &[usize]) -> (f64, Vec<f32>) {
        let stats = self.forward_backward(numbers, Act::Explore(0.0)).stats;
        (stats.loss.expect("a pass has a loss"), self.c.grad.clone())
    }

    /// The C-Net's and A-Net's gradients of the importance-weighted loss of a
    /// replayed batch (the rllib regime's update; RIAL's messages as sent, empty
    /// for the others), with the trainer's RNG reset to `noise_seed` first. Returns (loss, C-Net gradient, A-Net gradient).
    pub fn replayed_gradient(
        &mut self,
        (numbers, actions, messages): (&[usize], &[usize], &[usize]),
        weights: &[f32],
        noise_seed: u64,
    ) -> (f64, Vec<f32>, Vec<f32>) {
        self.rng = rng_from_seed(noise_seed);
        let replayed = Act::Replayed {
            actions,
            weights,
            messages,
        };
        let stats = self.forward_backward(numbers, replayed).stats;
        (
            stats.loss.expect("a pass has a loss"),
            self.c.grad.clone(),
            self.a.grad.clone(),
        )
    }

    /// The receivers' loss on a fixed batch with greedy actions, with the trainer's
    /// RNG reset to `noise_seed` first (so that the unit's noise repeats).
    pub fn loss_at(&mut self, numbers: &[usize], noise_seed: u64) -> f64 {
        self.rng = rng_from_seed(noise_seed);
        self.c_net_gradient(numbers).0
    }

    /// Resets the training RNG (tests hold the unit's noise fixed this way).
    pub fn reseed(&mut self, seed: u64) {
        self.rng = rng_from_seed(seed);
    }
}

/// A trained Matrix run as saved to disk (JSON): enough to evaluate it again.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedMatrixRun {
    /// Format version ([`SAVED_FORMAT`]; 1 from before the tag).
    pub format: u32,
    /// The task tag, `matrix` (none in format 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TaskKind>,
    /// The environment and channel.
    pub setup: MatrixSetup,
    /// The trainer's configuration.
    pub train: TrainConfig,
    /// The unit.
    pub unit: UnitKind,
    /// The run's seed.
    pub seed: u64,
    /// Iterations trained.
    pub iterations: usize,
    /// The C-Net.
    pub cnet: crate::networks::SavedNet,
    /// The A-Net.
    pub anet: crate::networks::SavedNet,
}

impl MatrixTrainer {
    /// The run's saved form.
    pub fn to_saved(&self) -> SavedMatrixRun {
        SavedMatrixRun {
            format: SAVED_FORMAT,
            task: Some(TaskKind::Matrix),
            setup: self.setup.clone(),
            train: (*self.cfg).clone(),
            unit: self.unit.kind(),
            seed: self.seed,
            iterations: self.iteration,
            cnet: self.c.net.to_saved(),
            anet: self.a.net.to_saved(),
        }
    }

    /// Rebuilds a trained run, checking that the networks fit the setup.
    pub fn from_saved(saved: SavedMatrixRun) -> Result<Self> {
        check_tag(saved.format, saved.task, TaskKind::Matrix)
            .map_err(|why| DiscoError::invalid("format", saved.format, why))?;
        let mut t = MatrixTrainer::new(saved.setup, saved.train.checked()?, saved.unit, saved.seed)?;
        let cnet = Net::from_saved(saved.cnet)?;
        let anet = Net::from_saved(saved.anet)?;
        if cnet.spec() != t.c.net.spec() || anet.spec() != t.a.net.spec() {
            return Err(DiscoError::invalid(
                "networks",
                "saved shapes",
                "the saved networks do not fit the saved setup and configuration",
            ));
        }
        t.c.net = cnet;
        t.a.net = anet;
        t.iteration = saved.iterations;
        // The unit as the last trained iteration had it (on its schedule).
        crate::learning::dial::agent::schedule_unit(&mut t.unit, &t.cfg, t.iteration.saturating_sub(1));
        Ok(t)
    }

    /// Loads a run saved by [`Self::save`]; a missing or corrupt file is a clear error.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let saved: SavedMatrixRun = crate::learning::task::read_saved(path, "Matrix")?;
        Self::from_saved(saved).map_err(|e| DiscoError::Malformed {
            path: path.to_path_buf(),
            why: e.to_string(),
        })
    }
}

impl Trainer for MatrixTrainer {
    fn train_iteration(&mut self, window: &mut TrainWindow) -> Result<()> {
        let s = self.train_step();
        if let Some(loss) = s.loss {
            window.update(loss, s.amplitude);
        }
        window.training_return(s.mean_return);
        Ok(())
    }

    /// Keeps the messages of the first 4 episodes.
    fn evaluate(&self, episodes: usize, rng: &mut Rng) -> Result<Evaluation> {
        let played = self.play(episodes, rng);
        Ok(Evaluation {
            mean_return: played.mean_return,
            amplitude: played.amplitude,
            messages: played.messages(4, self.setup.agents),
            scenes: Vec::new(),
        })
    }

    fn train_mode_return(&self, episodes: usize, rng: &mut Rng) -> Result<f64> {
        Ok(self.play_mode(episodes, rng, UnitMode::Train).mean_return)
    }

    fn gradient_diagnostics(
        &self,
        rng: &mut Rng,
    ) -> Result<Option<crate::communication::diagnostics::GradientDiagnostics>> {
        Ok(self.probe_gradients(rng))
    }

    fn comm_metrics(&self, rng: &mut Rng) -> Result<CommMetrics> {
        Ok(self.measure_comm(rng))
    }

    fn protocol(&self, episodes: usize, rng: &mut Rng) -> Result<Protocol> {
        let played = self.play(episodes, rng);
        let (sent, received) = played.codes(self.setup.numbers, self.setup.agents);
        Ok(Protocol {
            mean_return: played.mean_return,
            sent,
            received,
        })
    }

    fn save(&self, path: &std::path::Path) -> Result<()> {
        crate::io::write_json(path, &self.to_saved())
    }

    /// The no-communication baseline's channel stays cut.
    fn set_channel(&mut self, channel: Channel) -> Result<()> {
        self.setup.channel = super::agent::channel_for(self.unit.kind(), channel, self.setup.bits)?;
        Ok(())
    }
}

impl Task for MatrixSetup {
    fn cost_per_iteration(&self, train: &TrainConfig) -> f64 {
        // Per row: C-Net hidden -> bits; A-Net messages -> hidden -> hidden -> 2
        // (forward, weight gradient, input gradient); the rllib regime adds its
        // timesteps' forwards and a 4x wider head, roughly.
        let (c, a) = (train.c_hidden as f64, train.a_hidden as f64);
        let per_row = c * self.bits as f64 + self.received_width() as f64 * a + a * a + 2.0 * a;
        let rows = (train.batch * self.agents) as f64;
        let regime = match train.regime {
            Regime::Dial => 1.0,
            Regime::Rllib => 4.0,
        };
        3.0 * rows * per_row * regime
    }

    fn describe(&self) -> String {
        format!(
            "Matrix game N = {}, M = {}, {} bits, channel {}",
            self.agents,
            self.numbers,
            self.bits,
            self.channel.label()
        )
    }

    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "matrix": self })
    }

    fn check(&self) -> Result<()> {
        MatrixSetup::check(self)
    }

    fn protocol_axes(&self) -> [&'static str; 2] {
        ["input number", "message"]
    }

    fn check_unit(&self, unit: UnitKind, train: &TrainConfig) -> Result<()> {
        super::rial::sender_width(&unit.build(train.unit_params())?, self.bits).map(|_| ())
    }

    fn has_gradient_diagnostics(&self) -> bool {
        true
    }

    fn noisy_channel(&self) -> bool {
        self.channel != Channel::Identity
    }

    fn build(&self, train: &Checked<TrainConfig>, unit: UnitKind, seed: u64) -> Result<Box<dyn Trainer>> {
        Ok(Box::new(MatrixTrainer::new(self.clone(), train.clone(), unit, seed)?))
    }

    /// Loads a saved run and checks that it is of this setup.
    fn load(&self, path: &std::path::Path) -> Result<Box<dyn Trainer>> {
        let t = MatrixTrainer::load(path)?;
        let mut want = self.clone();
        want.channel = t.unit.kind().channel(want.channel);
        crate::learning::task::expect_setup(path, &t.setup, &want)?;
        Ok(Box::new(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn simple(bits: usize, channel: Channel) -> MatrixSetup {
        MatrixSetup {
            agents: 3,
            numbers: 4,
            bits,
            channel,
        }
    }

    fn small_cfg() -> Checked<TrainConfig> {
        TrainConfig {
            c_hidden: 8,
            a_hidden: 8,
            batch: 4,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap()
    }

    #[test]
    fn gather_and_scatter_are_adjoint() {
        let n = 4;
        let bits = 2;
        let table = receive_table(2, n);
        let m = Array2::from_shape_fn((2 * n, bits), |(r, b)| (r * 10 + b) as f32);
        let r = gather_received(m.view(), &table, n - 1);
        // Agent 1 of episode 0 hears agents 0, 2, 3.
        assert_eq!(r.row(1).to_vec(), vec![0.0, 1.0, 20.0, 21.0, 30.0, 31.0]);
        // <gather(m), d> == <m, scatter(d)> for any d.
        let d = Array2::from_shape_fn(r.raw_dim(), |(i, j)| ((i * 3 + j) % 7) as f32 - 3.0);
        let lhs: f32 = (&r * &d).sum();
        let s = scatter_received(d.view(), &table, n - 1, 2 * n, bits);
        let rhs: f32 = (&m * &s).sum();
        assert!((lhs - rhs).abs() < 1e-3);
    }

    /// The C-Net's analytic gradient against central differences of the receivers'
    /// loss, on a deterministic path (STE's forward is H(x): a finite difference of
    /// H is 0 almost everywhere, so we compare against DRU with its noise fixed,
    /// whose forward is smooth in x).
    #[test]
    // Parameters are perturbed in place by index.
    #[allow(clippy::needless_range_loop)]
    fn inter_agent_gradient_matches_finite_differences() {
        for channel in [Channel::Identity, Channel::BitFlip { p: 0.5, k: 1 }] {
            let mut t = MatrixTrainer::new(simple(2, channel), small_cfg(), UnitKind::Dru, 3).unwrap();
            let numbers = vec![0, 0, 0, 1, 2, 3, 3, 3, 3, 2, 1, 2];
            t.reseed(99);
            let (_, g) = t.c_net_gradient(&numbers);
            let nonzero = g.iter().filter(|v| v.abs() > 1e-6).count();
            assert!(nonzero > 0, "the C-Net gets gradient from the receivers");
            let h = 1e-2f32;
            for i in 0..t.c.net.n_params() {
                let orig = t.c.net.params[i];
                t.c.net.params[i] = orig + h;
                let lp = t.loss_at(&numbers, 99);
                t.c.net.params[i] = orig - h;
                let lm = t.loss_at(&numbers, 99);
                t.c.net.params[i] = orig;
                let fd = (lp - lm) / (2.0 * f64::from(h));
                assert!(
                    (fd - f64::from(g[i])).abs() < 2e-3 + 2e-2 * fd.abs(),
                    "{channel:?} param {i}: analytic {} vs fd {fd}",
                    g[i]
                );
            }
        }
    }

    /// The rllib regime's update: the importance-weighted Huber loss of
    /// replayed actions through a dueling A-Net, its gradients in both
    /// networks (the C-Net's reached only through the messages) against
    /// central differences, DRU's noise held fixed.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn replayed_weighted_huber_dueling_gradient_matches_finite_differences() {
        let mut cfg = small_cfg().into_inner();
        cfg.set_regime(Regime::Rllib);
        // The regime with small networks of ours (its own model is RLlib's 256-wide one).
        cfg.model = crate::networks::NetModel::Dial;
        cfg.dueling = 6;
        let cfg = cfg.checked().unwrap();
        let mut t = MatrixTrainer::new(simple(2, Channel::Identity), cfg, UnitKind::Dru, 3).unwrap();
        // Q starts near 0 and the targets are 0-3: large errors, on Huber's linear part.
        let numbers = vec![0, 0, 0, 1, 2, 3, 3, 3, 3, 2, 1, 2];
        let actions = vec![0, 1, 0, 1, 1, 1, 0, 0, 1, 1, 0, 1];
        let weights = [1.0, 0.5, 0.25, 0.8];
        let (_, gc, ga) = t.replayed_gradient((&numbers, &actions, &[]), &weights, 99);
        assert!(
            gc.iter().any(|v| v.abs() > 1e-6),
            "the C-Net gets gradient from the receivers"
        );
        let h = 1e-2f32;
        let mut worst = 0.0f64;
        for net in 0..2 {
            let n = if net == 0 {
                t.c.net.n_params()
            } else {
                t.a.net.n_params()
            };
            for i in 0..n {
                fn p(t: &mut MatrixTrainer, net: usize, i: usize) -> &mut f32 {
                    if net == 0 {
                        &mut t.c.net.params[i]
                    } else {
                        &mut t.a.net.params[i]
                    }
                }
                let orig = *p(&mut t, net, i);
                *p(&mut t, net, i) = orig + h;
                let lp = t.replayed_gradient((&numbers, &actions, &[]), &weights, 99).0;
                *p(&mut t, net, i) = orig - h;
                let lm = t.replayed_gradient((&numbers, &actions, &[]), &weights, 99).0;
                *p(&mut t, net, i) = orig;
                let fd = (lp - lm) / (2.0 * f64::from(h));
                let an = f64::from(if net == 0 { gc[i] } else { ga[i] });
                worst = worst.max((fd - an).abs());
                assert!(
                    (fd - an).abs() < 2e-3 + 2e-2 * fd.abs(),
                    "net {net} param {i}: analytic {an} vs fd {fd}"
                );
            }
        }
        assert!(worst < 2e-3, "{worst}");
    }

    /// The rllib regime samples `timesteps_per_iteration` episodes per
    /// iteration, learns only once `learning_starts` are stored, and then
    /// learns the Simple Matrix like the dial regime does.
    #[test]
    fn rllib_regime_fills_its_buffer_then_learns() {
        let mut cfg = TrainConfig::default();
        cfg.set_regime(Regime::Rllib);
        cfg.learning_starts = 200;
        let cfg = cfg.checked().unwrap();
        let mut t = MatrixTrainer::new(simple(2, Channel::Identity), cfg, UnitKind::StDru, 5).unwrap();
        let mut first_update = None;
        for it in 0..6_000 {
            let s = t.train_step();
            if s.loss.is_some() && first_update.is_none() {
                first_update = Some(it);
            }
        }
        // 4 episodes per iteration: the 200th is stored in iteration 49.
        assert_eq!(first_update, Some(49));
        assert_eq!(t.replay.as_ref().unwrap().timesteps, 24_000);
        let r = t.play(1_000, &mut rng_from_seed(3)).mean_return;
        assert!(r > 2.5, "{r}");
        // The dial regime refuses a prioritized buffer it does not have.
        let bad = TrainConfig {
            prioritized_alpha: 0.6,
            ..TrainConfig::default()
        };
        let e = MatrixTrainer::new(simple(2, Channel::Identity), bad.checked().unwrap(), UnitKind::Dru, 0).unwrap_err();
        assert!(e.to_string().contains("prioritized-alpha"), "{e}");
    }

    /// A temperature schedule reaches the trainer: a decaying tau trains
    /// otherwise than a constant one, and a "decay" whose end is its start
    /// trains bit for bit as the constant (rebuilding the unit draws nothing).
    #[test]
    fn a_tau_schedule_changes_training_and_a_flat_one_does_not() {
        let run = |schedule: crate::learning::config::Schedule, end: f32| {
            let cfg = TrainConfig {
                tau_schedule: schedule,
                tau_end: end,
                iterations: 40,
                ..(*small_cfg()).clone()
            }
            .checked()
            .unwrap();
            let mut t = MatrixTrainer::new(simple(2, Channel::Identity), cfg, UnitKind::Gs, 3).unwrap();
            (0..40).map(|_| t.train_step().loss.unwrap()).collect::<Vec<f64>>()
        };
        use crate::learning::config::Schedule;
        let constant = run(Schedule::Constant, 0.5);
        assert_eq!(run(Schedule::Linear, 1.0), constant);
        assert_ne!(run(Schedule::Exponential, 0.1), constant);
    }

    #[test]
    fn ste_gradient_is_nonzero_and_cut_channel_gives_zero() {
        let numbers = vec![0, 0, 0, 1, 2, 3, 3, 3, 3, 2, 1, 2];
        let mut t = MatrixTrainer::new(simple(2, Channel::Identity), small_cfg(), UnitKind::Ste, 1).unwrap();
        let (_, g) = t.c_net_gradient(&numbers);
        assert!(g.iter().any(|v| v.abs() > 1e-6), "STE passes gradient to the sender");
        // RIAL's senders learn from their own TD loss, cut channel or not;
        // nothing comes back through it (rial_senders_get_no_gradient_from_the_receivers).
        for unit in UnitKind::ALL
            .into_iter()
            .filter(|u| !crate::learning::dial::rial::is_rial(*u))
        {
            let mut t = MatrixTrainer::new(simple(2, Channel::Cut), small_cfg(), unit, 1).unwrap();
            let (_, g) = t.c_net_gradient(&numbers);
            assert!(
                g.iter().all(|&v| v == 0.0),
                "{unit}: a cut channel sends no gradient back"
            );
        }
    }

    /// The baselines through the same trainer: no-comm cuts even a perfect channel
    /// (no gradient back, zero causal influence: the receivers hear only zeros),
    /// while continuous messages carry gradient and, once trained, influence.
    /// For the optimal policy of the Simple Matrix (N = 3, M = 4), agent 1's
    /// message changes agent 0's answer only when agents 0 and 2 share a number,
    /// and then for one of the four intervened messages (H(1/4) = 0.811 bits).
    /// All numbers are equal in half the episodes and n0 = n2 in 12 of the other
    /// 60 tuples, so P(n0 = n2) = 0.5 + 0.5 x 0.2 = 0.6 and the influence is
    /// 0.6 x 0.811 = 0.49 bits; over 64 contexts the share is 0.6 +- 0.061, so
    /// [0.3, 0.7] is more than 3 sigma either side.
    #[test]
    fn baselines_cut_or_carry_the_channel_and_the_metrics_see_it() {
        let numbers = vec![0, 0, 0, 1, 2, 3, 3, 3, 3, 2, 1, 2];
        let cfg = TrainConfig {
            metric_contexts: 64,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap();
        let mut influence = Vec::new();
        for unit in UnitKind::BASELINES {
            let mut t = MatrixTrainer::new(simple(2, Channel::Identity), cfg.clone(), unit, 2).unwrap();
            let (_, g) = t.c_net_gradient(&numbers);
            let carries = g.iter().any(|v| v.abs() > 1e-6);
            assert_eq!(carries, unit == UnitKind::Continuous, "{unit}");
            for _ in 0..5000 {
                t.train_step();
            }
            let m = t.measure_comm(&mut rng_from_seed(5));
            // Evaluation-mode messages are a function of the number, so H(m | number) = 0
            // and the speaker consistency I(number; m) equals the entropy H(m).
            assert!(
                (m.speaker_consistency - m.message_entropy).abs() < 1e-9,
                "{unit}: {m:?}"
            );
            influence.push(m.causal_influence);
        }
        assert_eq!(influence[0], 0.0, "no-comm: {influence:?}");
        assert!((0.3..0.7).contains(&influence[1]), "continuous: {influence:?}");
    }

    /// A replayed batch of the Simple Matrix game (3 agents, 4 numbers, 2
    /// bits) from `seed`: numbers, uniform actions and messages, unit weights.
    fn replayed_batch(seed: u64, episodes: usize) -> (Vec<usize>, Vec<usize>, Vec<usize>, Vec<f32>) {
        let mut rng = rng_from_seed(seed);
        let mut numbers = vec![0usize; episodes * 3];
        for ep in numbers.chunks_exact_mut(3) {
            MatrixGame::sample_into(3, 4, &mut rng, ep);
        }
        let actions: Vec<usize> = (0..numbers.len()).map(|_| rng.random_range(0..2)).collect();
        let messages: Vec<usize> = (0..numbers.len()).map(|_| rng.random_range(0..4)).collect();
        (numbers, actions, messages, vec![1.0f32; episodes])
    }

    #[test]
    fn rial_senders_get_no_gradient_from_the_receivers() {
        // A replayed batch with its actions and messages held: perturbing the
        // receivers' A-Net changes their loss, and moves DIAL's senders'
        // gradient (STE, the control) but not RIAL's by a single bit.
        let setup = simple(2, Channel::Identity);
        let (numbers, actions, messages, weights) = replayed_batch(7, 16);
        for (unit, moves) in [(UnitKind::Rial, false), (UnitKind::Ste, true)] {
            let mut t = MatrixTrainer::new(setup.clone(), small_cfg(), unit, 3).unwrap();
            let batch = (numbers.as_slice(), actions.as_slice(), messages.as_slice());
            let (loss, c_before, a_before) = t.replayed_gradient(batch, &weights, 99);
            let mut noise = rng_from_seed(11);
            t.a.net
                .params
                .iter_mut()
                .for_each(|p| *p += 0.1 * (noise.random::<f32>() - 0.5));
            let (loss_after, c_after, a_after) = t.replayed_gradient(batch, &weights, 99);
            assert!(
                (loss - loss_after).abs() > 1e-4,
                "{unit}: the receivers' loss did not change"
            );
            assert_ne!(a_before, a_after, "{unit}");
            assert!(c_before.iter().any(|g| *g != 0.0), "{unit}: the senders learn nothing");
            assert_eq!(
                c_before != c_after,
                moves,
                "{unit}: the senders' gradient moved: {moves}"
            );
        }
    }

    #[test]
    fn rial_regresses_the_sent_messages_q_values_on_the_team_reward() {
        // The C-Net's gradient on a replayed batch is the finite difference of
        // (1/rows) sum_r loss(Q_m(number_r, message_r) - team reward_r): the
        // Q-value of the message each sender sent, and no other, against the
        // target its action had.
        let (numbers, actions, messages, weights) = replayed_batch(17, 8);
        let mut t = MatrixTrainer::new(simple(2, Channel::Identity), small_cfg(), UnitKind::Rial, 5).unwrap();
        let batch = (numbers.as_slice(), actions.as_slice(), messages.as_slice());
        let (_, grad, _) = t.replayed_gradient(batch, &weights, 1);
        let loss = |t: &MatrixTrainer| {
            let qm = t.c.net.predict(Obs::Index(numbers.clone()), None);
            let mut rewards = vec![0.0f32; 3];
            let mut total = 0.0f64;
            for (e, (ns, acts)) in numbers.chunks_exact(3).zip(actions.chunks_exact(3)).enumerate() {
                MatrixGame::rewards_into(ns, acts, &mut rewards);
                let team: f32 = rewards.iter().sum();
                for r in e * 3..(e + 1) * 3 {
                    total += f64::from(t.cfg.loss.value_and_grad(qm[[r, messages[r]]] - team).0);
                }
            }
            total / numbers.len() as f64
        };
        let largest = grad.iter().fold(0.0f32, |m, g| m.max(g.abs()));
        assert!(largest > 1e-3, "the message Q-values get no gradient");
        let h = 1e-2f32;
        for (i, &g) in grad.iter().enumerate() {
            let keep = t.c.net.params[i];
            t.c.net.params[i] = keep + h;
            let up = loss(&t);
            t.c.net.params[i] = keep - h;
            let down = loss(&t);
            t.c.net.params[i] = keep;
            let fd = (up - down) / (2.0 * f64::from(h));
            assert!(
                (fd - f64::from(g)).abs() < 1e-2 * f64::from(largest) + 1e-5,
                "parameter {i}: gradient {g} vs finite difference {fd}"
            );
        }
    }

    #[test]
    fn rial_learns_the_simple_matrix_game_above_the_no_comm_level() {
        // Without messages an agent's number says nothing about "same"
        // (P(all equal | own number) = 1/2), so every policy's expected return
        // is N/2. The threshold is that level plus five standard errors of
        // the evaluation mean (a return in [0, N] has SD at most N/2).
        let (n, episodes) = (3, 2000);
        let cfg = TrainConfig {
            batch: 32,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap();
        let mut t = MatrixTrainer::new(simple(2, Channel::Identity), cfg, UnitKind::Rial, 1).unwrap();
        for _ in 0..6000 {
            t.train_step();
        }
        let got = t.play(episodes, &mut rng_from_seed(5)).mean_return;
        let level = n as f64 / 2.0;
        let threshold = level + 5.0 * (n as f64 / 2.0) / (episodes as f64).sqrt();
        assert!(
            got > threshold,
            "RIAL {got:.3} vs the no-comm level {level} (threshold {threshold:.3})"
        );
        // And its evaluation sends hard bits, read off the greedy message.
        let played = t.play(8, &mut rng_from_seed(6));
        assert!(played.sent.iter().all(|&b| b == 0.0 || b == 1.0));
    }

    #[test]
    fn rial_trains_in_the_rllib_regime_from_the_messages_it_stored() {
        let mut cfg = TrainConfig::default();
        cfg.set_regime(Regime::Rllib);
        (cfg.learning_starts, cfg.replay) = (8, 64);
        let mut t =
            MatrixTrainer::new(simple(2, Channel::Identity), cfg.checked().unwrap(), UnitKind::Rial, 2).unwrap();
        let before = t.c.net.params.clone();
        let mut losses = 0;
        for _ in 0..20 {
            losses += usize::from(t.train_step().loss.is_some());
        }
        assert!(losses > 0, "no update once the buffer filled");
        assert_ne!(before, t.c.net.params, "the message Q-values did not learn");
        let replay = t.replay.as_ref().unwrap();
        assert!(replay.messages[..replay.len * 3].iter().all(|&m| m < 4));
    }

    #[test]
    fn bad_setups_are_clear_errors() {
        let bad_bits = MatrixSetup {
            agents: 5,
            numbers: 256,
            bits: 7,
            channel: Channel::Identity,
        };
        let e = bad_bits.check().unwrap_err().to_string();
        assert!(e.contains("bits") && e.contains("256"), "{e}");
        let mut s = simple(2, Channel::Identity);
        s.agents = 1;
        assert!(s.check().unwrap_err().to_string().contains("agents"));
        let e = TrainConfig {
            iterations: 0,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap_err()
        .to_string();
        assert!(e.contains("iterations"), "{e}");
        assert!(simple(2, Channel::Identity)
            .build(&small_cfg(), UnitKind::Ste, 0)
            .is_ok());
        let too_few_bits = MatrixSetup {
            bits: 1,
            ..simple(2, Channel::Identity)
        };
        let e = too_few_bits
            .build(&small_cfg(), UnitKind::Ste, 0)
            .err()
            .expect("1 bit for 4 numbers");
        assert!(e.to_string().contains("bits"), "{e}");
    }

    #[test]
    fn saved_runs_load_back_to_the_same_evaluation() {
        let setup = simple(3, Channel::BitFlip { p: 0.5, k: 1 });
        let cfg = TrainConfig {
            iterations: 50,
            ..small_cfg().into_inner()
        }
        .checked()
        .unwrap();
        let trainer = crate::learning::task::train_run(&setup, &cfg, UnitKind::StGs, 4, 5e-5, |_, _| Ok(()))
            .unwrap()
            .trainer;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.json");
        trainer.save(&path).unwrap();
        let back = setup.load(&path).unwrap();
        let a = trainer.protocol(50, &mut rng_from_seed(1)).unwrap();
        let b = back.protocol(50, &mut rng_from_seed(1)).unwrap();
        assert_eq!(a.mean_return, b.mean_return);
        assert_eq!(a.received, b.received);
        // A run of another setup is refused, naming both.
        let e = simple(2, Channel::Identity)
            .load(&path)
            .err()
            .expect("another setup")
            .to_string();
        assert!(e.contains("run.json") && e.contains("3 bits"), "{e}");
        std::fs::write(&path, "{ not json").unwrap();
        let e = MatrixTrainer::load(&path).unwrap_err().to_string();
        assert!(e.contains("run.json"), "{e}");
        let e = MatrixTrainer::load(&dir.path().join("missing.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.json"), "{e}");
    }
}
