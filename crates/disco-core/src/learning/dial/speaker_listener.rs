//! DIAL on the speaker-listener scenario: 25-step episodes, two different agents
//! (the speaker has only a C-Net, the listener only an A-Net), DQN with a replay
//! buffer and soft-updated target networks.
//!
//! One iteration is one environment step (with exploration and training-mode
//! messages) and, once `learning_starts` transitions are stored, one update on a
//! batch drawn from the replay buffer. At update time the messages are recomputed
//! from the stored speaker observations with fresh unit noise, so the listener's
//! TD loss sends its gradient through the unit into the speaker's C-Net; the
//! TD target uses the target C-Net and A-Net. The listener hears the speaker's
//! message of the same step (the speaker's observation does not change within an
//! episode, so the one-step delay of MPE's own channel would change nothing but
//! the first step). A truncation at 25 steps is not a termination: the target
//! bootstraps.
//!
//! That is the dial regime. In the rllib regime ([`crate::learning::dqn`]) an iteration
//! is `timesteps_per_iteration` environment steps in rollout fragments, one
//! update per fragment from a prioritized buffer (importance-weighted loss,
//! new priorities |TD| + 1e-6), double-Q targets, the Huber loss and the
//! target networks copied every `target_update_every` timesteps.

use ndarray::{Array2, ArrayView2};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::communication::channel::Channel;
use crate::communication::metrics::CommMetrics;
use crate::communication::units::{DiscretizationUnit, Estimator, UnitKind, UnitMode};
use crate::environments::{Integration, SpeakerListener, EPISODE_STEPS, LISTENER_ACTIONS, LISTENER_OBS, SPEAKER_OBS};
use crate::error::{DiscoError, Result};
use crate::learning::config::{Checked, TrainConfig};
use crate::learning::dqn::{bootstrap_value, Regime, ReplaySampler, TargetSchedule, TargetUpdate};
use crate::learning::saved::{check_tag, TaskKind, SAVED_FORMAT};
use crate::learning::task::{Evaluation, Protocol, Scene, Task, TrainWindow, Trainer};
use crate::networks::{InputSpec, Net, NetCache, NetSpec, Obs, ObsRef};
use crate::rng::{derive_seed, rng_from_seed, Rng};

use super::agent::{
    amplitude, greedy, score_backward_in, send_backward_in, send_train, send_train_in, Learner, MessageCache,
    RunningBaseline,
};
use super::rial::Pick;
use crate::communication::message::{message_index, MAX_BITS};

mod probe;

/// The environment and message side of a speaker-listener experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlSetup {
    /// Bits per message (the paper: 3).
    pub bits: usize,
    /// The channel.
    pub channel: Channel,
    /// The integration order of the reference (v3: the paper's era).
    pub integration: Integration,
}

impl SlSetup {
    /// Validates the setup.
    pub fn check(&self) -> Result<()> {
        if self.bits == 0 || self.bits > MAX_BITS {
            return Err(DiscoError::invalid(
                "bits",
                self.bits,
                format!("the message size must be in 1..={MAX_BITS}"),
            ));
        }
        self.channel.check(self.bits)
    }
}

/// One evaluation's outcome.
#[derive(Debug, Clone)]
pub struct SlEvalOutcome {
    /// Mean episode return (2 x the sum of the per-step reward, as RLlib reports).
    pub mean_return: f64,
    /// Mean |x| of the speaker's logits.
    pub amplitude: f64,
    /// The message sent in each evaluation episode (its first step), bits as 0/1.
    pub messages: Array2<u8>,
    /// The first episodes' scenes.
    pub scenes: Vec<Scene>,
    /// counts\[goal\]\[message\] of messages as sent (every step of every episode).
    pub sent_codes: Array2<u64>,
    /// counts\[goal\]\[message\] as received.
    pub received_codes: Array2<u64>,
}

struct Replay {
    cap: usize,
    next: usize,
    len: usize,
    s: Vec<[f32; SPEAKER_OBS]>,
    l: Vec<[f32; LISTENER_OBS]>,
    a: Vec<usize>,
    /// RIAL's message as sent (0 for the others, whose messages are recomputed).
    m: Vec<usize>,
    r: Vec<f32>,
    s2: Vec<[f32; SPEAKER_OBS]>,
    l2: Vec<[f32; LISTENER_OBS]>,
    sampler: ReplaySampler,
}

impl Replay {
    fn new(cap: usize, sampler: ReplaySampler) -> Self {
        Self {
            sampler,
            cap,
            next: 0,
            len: 0,
            s: vec![[0.0; SPEAKER_OBS]; cap],
            l: vec![[0.0; LISTENER_OBS]; cap],
            a: vec![0; cap],
            m: vec![0; cap],
            r: vec![0.0; cap],
            s2: vec![[0.0; SPEAKER_OBS]; cap],
            l2: vec![[0.0; LISTENER_OBS]; cap],
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn push(&mut self, s: [f32; 3], l: [f32; 8], (a, m): (usize, usize), r: f32, s2: [f32; 3], l2: [f32; 8]) {
        let i = self.next;
        self.s[i] = s;
        self.l[i] = l;
        self.a[i] = a;
        self.m[i] = m;
        self.r[i] = r;
        self.s2[i] = s2;
        self.l2[i] = l2;
        self.sampler.stored(i);
        self.next = (self.next + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }
}

fn f32s<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

fn rows<const N: usize>(v: &[[f32; N]]) -> Array2<f32> {
    Array2::from_shape_fn((v.len(), N), |(r, c)| v[r][c])
}

/// Q-values of the listener at `l` hearing the speaker at `s` through the unit
/// (training mode, fresh noise) and the channel, with the given (speaker,
/// listener) networks, without a cache.
fn next_q(
    (unit, channel, bits): (&DiscretizationUnit, &Channel, usize),
    (c, a): (&Net, &Net),
    s: &Array2<f32>,
    l: &Array2<f32>,
    rng: &mut Rng,
) -> Array2<f32> {
    let x = super::rial::message_logits(unit, c.predict(Obs::Dense(s.clone()), None), bits);
    let (m, _) = send_train(unit, channel, x.view(), bits, |m| m.to_owned(), rng);
    a.predict(Obs::Dense(l.clone()), Some(m))
}

/// A replayed batch: the speaker's and listener's observations (now and
/// next) and the listener's bootstrap Q-values at the next step.
struct Replayed {
    s: Array2<f32>,
    s2: Array2<f32>,
    l: Array2<f32>,
    q2: Array2<f32>,
    q2_online: Option<Array2<f32>>,
}

/// DIAL on the speaker-listener scenario, one run.
pub struct SlTrainer {
    setup: SlSetup,
    cfg: Checked<TrainConfig>,
    seed: u64,
    unit: DiscretizationUnit,
    /// The speaker's C-Net (goal colour -> one logit per bit).
    pub c: Learner,
    /// The listener's A-Net (own observation + message -> 5 Q-values).
    pub a: Learner,
    c_target: Net,
    a_target: Net,
    env: SpeakerListener,
    obs: ([f32; SPEAKER_OBS], [f32; LISTENER_OBS]),
    replay: Replay,
    rng: Rng,
    iteration: usize,
    /// Environment timesteps sampled so far.
    timesteps: usize,
    targets: TargetSchedule,
    episode_return: f64,
    finished_returns: Vec<f64>,
    /// The update's buffers (both networks' caches, the message path), reused.
    work: (NetCache, NetCache, MessageCache),
    /// The score-function method's running baseline (unused by the others).
    baseline: RunningBaseline,
}

impl std::fmt::Debug for SlTrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SlTrainer")
            .field("setup", &self.setup)
            .field("iteration", &self.iteration)
            .finish()
    }
}

impl SlTrainer {
    /// A fresh trainer.
    pub fn new(mut setup: SlSetup, cfg: Checked<TrainConfig>, kind: UnitKind, seed: u64) -> Result<Self> {
        setup.check()?;
        let unit = kind.build(cfg.unit_params())?;
        // The no-communication baseline cuts whatever channel the experiment has.
        setup.channel = kind.channel(setup.channel);
        let mut init = rng_from_seed(derive_seed(seed, &["init"]));
        let c = Learner::new(
            NetSpec {
                input: InputSpec::Dense(SPEAKER_OBS),
                msg_in: 0,
                hidden: cfg.model.hidden(vec![cfg.c_hidden]),
                out: super::rial::sender_width(&unit, setup.bits)?,
                dueling: 0,
                model: cfg.model,
            },
            &cfg,
            &mut init,
        )?;
        let a = Learner::new(
            NetSpec {
                input: InputSpec::Dense(LISTENER_OBS),
                msg_in: setup.bits,
                hidden: cfg.model.hidden(vec![cfg.a_hidden, cfg.a_hidden]),
                out: LISTENER_ACTIONS,
                dueling: cfg.dueling,
                model: cfg.model,
            },
            &cfg,
            &mut init,
        )?;
        let mut env = SpeakerListener::new(setup.integration);
        let mut rng = rng_from_seed(derive_seed(seed, &["train"]));
        let (s, l) = env.reset_with(&mut rng);
        Ok(Self {
            c_target: c.net.clone(),
            a_target: a.net.clone(),
            replay: Replay::new(
                cfg.replay,
                ReplaySampler::new(cfg.replay, cfg.prioritized_alpha, cfg.prioritized_beta),
            ),
            targets: TargetSchedule::new(cfg.target_update_every, cfg.target_tau),
            timesteps: 0,
            obs: (f32s(s), f32s(l)),
            setup,
            cfg,
            seed,
            unit,
            c,
            a,
            env,
            rng,
            iteration: 0,
            episode_return: 0.0,
            finished_returns: Vec::new(),
            work: Default::default(),
            baseline: RunningBaseline::default(),
        })
    }

    /// Acts one step in the environment; stores the transition.
    fn act(&mut self) -> Result<()> {
        let (s, l) = self.obs;
        let x = self.c.net.predict(Obs::Dense(rows(&[s])), None);
        let eps = self.cfg.epsilon(self.timesteps);
        let (sent, m) = if self.unit.discretizer().estimator() == Estimator::QLearning {
            let mut cache = MessageCache::default();
            let route = |m: ArrayView2<f32>, out: &mut Array2<f32>| *out = m.to_owned();
            let path = (x.view(), self.setup.bits);
            let (chosen, m) = super::rial::send_in(
                &self.setup.channel,
                path,
                Pick::Explore(eps),
                route,
                &mut self.rng,
                &mut cache,
            );
            (chosen[0], m.clone())
        } else {
            let (m, _) = send_train(
                &self.unit,
                &self.setup.channel,
                x.view(),
                self.setup.bits,
                |m| m.to_owned(),
                &mut self.rng,
            );
            (0, m)
        };
        let q = self.a.net.predict(Obs::Dense(rows(&[l])), Some(m));
        let action = if self.rng.random::<f32>() < eps {
            self.rng.random_range(0..LISTENER_ACTIONS)
        } else {
            greedy(q.view(), 0)
        };
        let out = self.env.step(action)?;
        let team = out.rewards[0] + out.rewards[1];
        self.episode_return += team;
        let (s2, l2) = (f32s(out.speaker_obs), f32s(out.listener_obs));
        self.replay.push(s, l, (action, sent), team as f32, s2, l2);
        self.timesteps += 1;
        if out.truncations[0] {
            self.finished_returns.push(self.episode_return);
            self.episode_return = 0.0;
            let (s, l) = self.env.reset_with(&mut self.rng);
            self.obs = (f32s(s), f32s(l));
        } else {
            self.obs = (s2, l2);
        }
        Ok(())
    }

    /// One update from the replay buffer; returns (loss, amplitude).
    fn update(&mut self) -> (f64, f64) {
        let out = self.gradients();
        self.a.step(self.cfg.grad_clip);
        self.c.step(self.cfg.grad_clip);
        match self.targets.after_update(self.timesteps) {
            TargetUpdate::Soft(tau) => {
                self.a_target.soft_update_from(&self.a.net, tau);
                self.c_target.soft_update_from(&self.c.net, tau);
            }
            TargetUpdate::Copy => {
                self.a_target.params.copy_from_slice(&self.a.net.params);
                self.c_target.params.copy_from_slice(&self.c.net.params);
            }
            TargetUpdate::Keep => {}
        }
        out
    }

    /// A replayed batch's observations and its listener's bootstrap Q-values:
    /// r + gamma * Q_target(l', a') takes a' as the target's own argmax or,
    /// with double Q, the online networks' (messages in training mode).
    fn replayed(&mut self, idx: &[usize]) -> Replayed {
        let pick = |v: &Vec<[f32; 3]>| rows(&idx.iter().map(|&i| v[i]).collect::<Vec<_>>());
        let pick8 = |v: &Vec<[f32; 8]>| rows(&idx.iter().map(|&i| v[i]).collect::<Vec<_>>());
        let (s, s2) = (pick(&self.replay.s), pick(&self.replay.s2));
        let (l, l2) = (pick8(&self.replay.l), pick8(&self.replay.l2));
        let path = (&self.unit, &self.setup.channel, self.setup.bits);
        let q2 = next_q(path, (&self.c_target, &self.a_target), &s2, &l2, &mut self.rng);
        let q2_online = self
            .cfg
            .double_q
            .then(|| next_q(path, (&self.c.net, &self.a.net), &s2, &l2, &mut self.rng));
        Replayed {
            s,
            s2,
            l,
            q2,
            q2_online,
        }
    }

    /// The TD loss's gradients of a replayed batch, left in `a.grad` and `c.grad`;
    /// returns (loss, amplitude).
    fn gradients(&mut self) -> (f64, f64) {
        let b = self.cfg.batch;
        let (idx, weights) = self.replay.sampler.sample(self.replay.len, b, &mut self.rng);
        if self.unit.discretizer().estimator() == Estimator::QLearning {
            return self.rial_gradients(&idx, &weights);
        }
        let Replayed {
            s, l, q2, q2_online, ..
        } = self.replayed(&idx);
        let bits = self.setup.bits;
        // Online: messages recomputed from the stored speaker observations.
        let (c_cache, a_cache, msg) = &mut self.work;
        let x = self.c.net.forward_in(ObsRef::Dense(s.view()), None, c_cache);
        let amp = amplitude(x);
        let route = |m: ArrayView2<f32>, out: &mut Array2<f32>| *out = m.to_owned();
        let m = send_train_in(
            &self.unit,
            &self.setup.channel,
            x.view(),
            bits,
            route,
            &mut self.rng,
            msg,
        );
        let q = self.a.net.forward_in(ObsRef::Dense(l.view()), Some(m.view()), a_cache);
        let mut dq = Array2::zeros(q.raw_dim());
        let mut loss = 0.0f64;
        let mut td_abs = Vec::with_capacity(b);
        let mut sender_loss = Vec::with_capacity(b);
        for (r, &i) in idx.iter().enumerate() {
            let target_row = q2.row(r);
            let target_row = target_row.as_slice().expect("row-major");
            let online_row = q2_online.as_ref().map(|q| q.row(r).to_vec());
            let best = bootstrap_value(target_row, online_row.as_deref());
            let y = self.replay.r[i] + self.cfg.gamma * best;
            let a = self.replay.a[i];
            let err = q[[r, a]] - y;
            let (l, g) = self.cfg.loss.value_and_grad(err);
            loss += f64::from(weights[r] * l);
            sender_loss.push(weights[r] * l);
            dq[[r, a]] = weights[r] * g / b as f32;
            td_abs.push(f64::from(err.abs()));
        }
        self.replay.sampler.update(&idx, &td_abs);
        self.a.zero_grad();
        self.c.zero_grad();
        let score = self.unit.discretizer().estimator() == Estimator::ScoreFunction;
        let dm = self.a.net.backward_in(a_cache, dq.view(), &mut self.a.grad, !score);
        let dx = if score {
            // The speaker's L: the listener's loss on the transition that heard it
            // (none through a cut channel: nobody heard it).
            let base = self.baseline.get(self.cfg.reinforce_baseline);
            let heard = self.setup.channel != Channel::Cut;
            let w: Vec<f32> = sender_loss
                .iter()
                .map(|&l| {
                    if heard {
                        (f64::from(l) - base) as f32 / b as f32
                    } else {
                        0.0
                    }
                })
                .collect();
            let mean = sender_loss.iter().map(|&l| f64::from(l)).sum::<f64>() / b as f64;
            self.baseline.update(mean, self.cfg.reinforce_baseline_rate);
            let entropy = if heard { self.cfg.entropy_coef } else { 0.0 };
            score_backward_in(msg, x.view(), &w, (entropy, 1.0 / b as f32))
        } else {
            let dm = dm.expect("the A-Net has a message input");
            let unroute = |d: ArrayView2<f32>, out: &mut Array2<f32>| *out = d.to_owned();
            send_backward_in(&self.unit, &self.setup.channel, msg, dm.view(), unroute)
        };
        self.c.net.backward_in(c_cache, dx.view(), &mut self.c.grad, false);
        (loss / b as f64, amp)
    }

    /// RIAL's update of a replayed batch ([`super::rial`]): the listener hears
    /// the message the speaker sent when the transition was stored (through a
    /// fresh channel draw) and learns as every method's listener does, its
    /// target hearing the target speaker's greedy message; the speaker's
    /// Q-value of the message it sent is regressed on r + gamma max_m'
    /// Q_target(s', m') (with double Q, at the online speaker's argmax), its
    /// own bootstrap through the target C-Net. No gradient crosses the channel.
    /// Returns (the listener's loss, amplitude).
    fn rial_gradients(&mut self, idx: &[usize], weights: &[f32]) -> (f64, f64) {
        let b = self.cfg.batch;
        let Replayed {
            s,
            s2,
            l,
            q2,
            q2_online,
        } = self.replayed(idx);
        let bits = self.setup.bits;
        let qm2 = self.c_target.predict(Obs::Dense(s2.clone()), None);
        let qm2_online = self.cfg.double_q.then(|| self.c.net.predict(Obs::Dense(s2), None));
        let (c_cache, a_cache, msg) = &mut self.work;
        let qm = self.c.net.forward_in(ObsRef::Dense(s.view()), None, c_cache);
        let amp = amplitude(&super::rial::bit_gaps(qm.view(), bits));
        let sent: Vec<usize> = idx.iter().map(|&i| self.replay.m[i]).collect();
        let route = |m: ArrayView2<f32>, out: &mut Array2<f32>| *out = m.to_owned();
        let (_, heard) = super::rial::send_in(
            &self.setup.channel,
            (qm.view(), bits),
            Pick::Given(&sent),
            route,
            &mut self.rng,
            msg,
        );
        let q = self
            .a
            .net
            .forward_in(ObsRef::Dense(l.view()), Some(heard.view()), a_cache);
        let mut dq = Array2::zeros(q.raw_dim());
        let mut dqm = Array2::zeros(qm.raw_dim());
        let mut loss = 0.0f64;
        let mut td_abs = Vec::with_capacity(b);
        for (r, &i) in idx.iter().enumerate() {
            let online = q2_online.as_ref().map(|q| q.row(r).to_vec());
            let best = bootstrap_value(q2.row(r).as_slice().expect("row-major"), online.as_deref());
            let y = self.replay.r[i] + self.cfg.gamma * best;
            let a = self.replay.a[i];
            let err = q[[r, a]] - y;
            let (lv, g) = self.cfg.loss.value_and_grad(err);
            loss += f64::from(weights[r] * lv);
            dq[[r, a]] = weights[r] * g / b as f32;
            td_abs.push(f64::from(err.abs()));
            let online_m = qm2_online.as_ref().map(|q| q.row(r).to_vec());
            let best_m = bootstrap_value(qm2.row(r).as_slice().expect("row-major"), online_m.as_deref());
            let y_m = self.replay.r[i] + self.cfg.gamma * best_m;
            let (_, gm) = self.cfg.loss.value_and_grad(qm[[r, sent[r]]] - y_m);
            dqm[[r, sent[r]]] = weights[r] * gm / b as f32;
        }
        self.replay.sampler.update(idx, &td_abs);
        self.a.zero_grad();
        self.c.zero_grad();
        self.a.net.backward_in(a_cache, dq.view(), &mut self.a.grad, false);
        self.c.net.backward_in(c_cache, dqm.view(), &mut self.c.grad, false);
        (loss / b as f64, amp)
    }

    /// One training iteration: in the dial regime one environment step, then
    /// one update once `learning_starts` transitions are stored; in the rllib
    /// regime `timesteps_per_iteration` steps, one update after each rollout
    /// fragment once `learning_starts` are stored. Returns (loss, amplitude)
    /// of the (last) update, if there was one.
    pub fn train_step(&mut self) -> Result<Option<(f64, f64)>> {
        super::agent::schedule_unit(&mut self.unit, &self.cfg, self.iteration);
        let (steps, fragment) = match self.cfg.regime {
            Regime::Dial => (1, 1),
            Regime::Rllib => (self.cfg.timesteps_per_iteration, self.cfg.rollout_fragment),
        };
        let mut last = None;
        let mut sampled = 0;
        while sampled < steps {
            let k = fragment.min(steps - sampled);
            for _ in 0..k {
                self.act()?;
            }
            sampled += k;
            // --update-every (the dial regime only) skips the updates of all
            // but every k-th iteration.
            if self.replay.len >= self.cfg.learning_starts.max(self.cfg.batch) && self.cfg.updates_at(self.iteration) {
                last = Some(self.update());
            }
        }
        self.iteration += 1;
        Ok(last)
    }

    /// The norm of the C-Net's gradient of the listener's TD loss on a replayed
    /// batch (for the inter-agent gradient test); changes no parameter.
    pub fn c_net_gradient_norm(&mut self) -> f64 {
        self.gradients();
        self.c.grad.iter().map(|g| f64::from(*g).powi(2)).sum::<f64>().sqrt()
    }

    /// Returns of the training episodes finished since the last call.
    pub fn take_train_returns(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.finished_returns)
    }

    /// The speaker's logits at these observations as the unit reads them
    /// (RIAL's: its message Q-values' per-bit gaps, [`super::rial::message_logits`]).
    pub fn logits(&self, speaker: &[[f32; SPEAKER_OBS]]) -> Array2<f32> {
        super::rial::message_logits(
            &self.unit,
            self.c.net.predict(Obs::Dense(rows(speaker)), None),
            self.setup.bits,
        )
    }

    /// Greedy evaluation with the unit in evaluation mode, on fresh episodes from `rng`.
    pub fn play(&self, episodes: usize, rng: &mut Rng, keep_scenes: usize) -> Result<SlEvalOutcome> {
        self.play_mode(episodes, rng, keep_scenes, UnitMode::Eval)
    }

    /// [`SlTrainer::play`] with the unit in `mode`.
    pub fn play_mode(
        &self,
        episodes: usize,
        rng: &mut Rng,
        keep_scenes: usize,
        mode: UnitMode,
    ) -> Result<SlEvalOutcome> {
        let bits = self.setup.bits;
        let mut env = SpeakerListener::new(self.setup.integration);
        let mut total = 0.0f64;
        let mut amp = 0.0f64;
        let mut messages = Array2::zeros((episodes, bits));
        let mut scenes = Vec::new();
        let mut sent_codes = Array2::zeros((3, 1 << bits));
        let mut received_codes = Array2::zeros((3, 1 << bits));
        for ep in 0..episodes {
            let (s, l) = env.reset_with(rng);
            let (mut s, mut l) = (f32s(s), f32s(l));
            let st = *env.state();
            let mut scene = Scene {
                landmarks: st.landmarks.map(f32s).to_vec(),
                colors: crate::environments::LANDMARK_COLORS.to_vec(),
                goal: st.goal,
                path: vec![f32s(st.listener_pos)],
            };
            for t in 0..EPISODE_STEPS {
                let x = self.logits(&[s]);
                amp += amplitude(&x);
                let m = self.unit.forward_mode(mode, x.view(), rng);
                let (received, _) = self.setup.channel.forward(m.view(), bits, rng);
                let row = m.row(0);
                sent_codes[[st.goal, message_index(row.as_slice().expect("row-major"))]] += 1;
                let rrow = received.row(0);
                received_codes[[st.goal, message_index(rrow.as_slice().expect("row-major"))]] += 1;
                if t == 0 {
                    for b in 0..bits {
                        messages[[ep, b]] = u8::from(m[[0, b]] > 0.5);
                    }
                }
                let q = self.a.net.predict(Obs::Dense(rows(&[l])), Some(received));
                let out = env.step(greedy(q.view(), 0))?;
                total += out.rewards[0] + out.rewards[1];
                s = f32s(out.speaker_obs);
                l = f32s(out.listener_obs);
                scene.path.push(f32s(env.state().listener_pos));
            }
            if scenes.len() < keep_scenes {
                scenes.push(scene);
            }
        }
        Ok(SlEvalOutcome {
            mean_return: total / episodes as f64,
            amplitude: amp / (episodes * EPISODE_STEPS) as f64,
            messages,
            scenes,
            sent_codes,
            received_codes,
        })
    }
}

impl SlTrainer {
    /// The communication metrics of the current networks, unit in evaluation mode
    /// ([`CommMetrics`]): the speaker is shown each goal `metric_draws` times (goals
    /// are uniform) for H(m) and I(goal; m); for the causal influence, in each of
    /// `metric_contexts` listener states (a fresh episode run greedily for a random
    /// number of steps) the message is set to the one sent for each goal in turn
    /// (its first draw), passed through the channel, and the greedy action read off.
    pub fn measure_comm(&self, rng: &mut Rng) -> Result<CommMetrics> {
        let bits = self.setup.bits;
        let draws = self.cfg.metric_draws;
        let goals: Vec<usize> = (0..3).flat_map(|g| std::iter::repeat_n(g, draws)).collect();
        let speaker: Vec<[f32; SPEAKER_OBS]> = goals
            .iter()
            .map(|&g| f32s(crate::environments::LANDMARK_COLORS[g]))
            .collect();
        let x = self.logits(&speaker);
        let msgs = self.unit.forward_eval(x.view(), rng);
        let mut joint = Array2::zeros((3, 1 << bits));
        for (r, &g) in goals.iter().enumerate() {
            joint[[g, message_index(msgs.row(r).as_slice().expect("row-major"))]] += 1;
        }

        let mut env = SpeakerListener::new(self.setup.integration);
        let mut actions = Vec::with_capacity(self.cfg.metric_contexts);
        for _ in 0..self.cfg.metric_contexts {
            let (mut s, mut l) = env.reset_with(rng);
            for _ in 0..rng.random_range(0..EPISODE_STEPS) {
                let x = self.logits(&[f32s(s)]);
                let m = self.unit.forward_eval(x.view(), rng);
                let (received, _) = self.setup.channel.forward(m.view(), bits, rng);
                let q = self.a.net.predict(Obs::Dense(rows(&[f32s(l)])), Some(received));
                let out = env.step(greedy(q.view(), 0))?;
                (s, l) = (out.speaker_obs, out.listener_obs);
            }
            let intervened = Array2::from_shape_fn((3, bits), |(g, b)| msgs[[g * draws, b]]);
            let (received, _) = self.setup.channel.forward(intervened.view(), bits, rng);
            let listener = rows(&[f32s(l); 3]);
            let q = self.a.net.predict(Obs::Dense(listener), Some(received));
            actions.push((0..3).map(|g| greedy(q.view(), g)).collect());
        }
        Ok(CommMetrics::from_counts_and_actions(&joint, &actions, LISTENER_ACTIONS))
    }
}

/// A trained speaker-listener run as saved to disk (JSON): enough to evaluate it again.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedSlRun {
    /// Format version ([`SAVED_FORMAT`]; 1 from before the tag).
    pub format: u32,
    /// The task tag, `speaker_listener` (none in format 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TaskKind>,
    /// Message size, channel, integration order.
    pub setup: SlSetup,
    /// The trainer's configuration.
    pub train: TrainConfig,
    /// The unit.
    pub unit: UnitKind,
    /// The run's seed.
    pub seed: u64,
    /// Iterations trained.
    pub iterations: usize,
    /// The speaker's C-Net.
    pub speaker: crate::networks::SavedNet,
    /// The listener's A-Net.
    pub listener: crate::networks::SavedNet,
}

impl SlTrainer {
    /// Its message size, channel and physics.
    pub fn setup(&self) -> &SlSetup {
        &self.setup
    }

    /// Loads a run saved by [`Trainer::save`]; a missing, corrupt or
    /// ill-shaped file is a clear error naming it.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let malformed = |why: String| DiscoError::Malformed {
            path: path.to_path_buf(),
            why,
        };
        let saved: SavedSlRun = crate::learning::task::read_saved(path, "speaker-listener")?;
        check_tag(saved.format, saved.task, TaskKind::SpeakerListener).map_err(malformed)?;
        let train = saved.train.checked().map_err(|e| malformed(e.to_string()))?;
        let mut t = SlTrainer::new(saved.setup, train, saved.unit, saved.seed).map_err(|e| malformed(e.to_string()))?;
        let speaker = Net::from_saved(saved.speaker).map_err(|e| malformed(e.to_string()))?;
        let listener = Net::from_saved(saved.listener).map_err(|e| malformed(e.to_string()))?;
        if speaker.spec() != t.c.net.spec() || listener.spec() != t.a.net.spec() {
            return Err(malformed(
                "the saved networks do not fit the saved setup and configuration".into(),
            ));
        }
        t.c.net = speaker;
        t.a.net = listener;
        t.iteration = saved.iterations;
        // The unit as the last trained iteration had it (on its schedule).
        crate::learning::dial::agent::schedule_unit(&mut t.unit, &t.cfg, t.iteration.saturating_sub(1));
        Ok(t)
    }
}

impl Trainer for SlTrainer {
    fn train_iteration(&mut self, window: &mut TrainWindow) -> Result<()> {
        if let Some((loss, amp)) = self.train_step()? {
            window.update(loss, amp);
        }
        for r in self.take_train_returns() {
            window.training_return(r);
        }
        Ok(())
    }

    /// Keeps the first two episodes' scenes.
    fn evaluate(&self, episodes: usize, rng: &mut Rng) -> Result<Evaluation> {
        let ev = self.play(episodes, rng, 2)?;
        Ok(Evaluation {
            mean_return: ev.mean_return,
            amplitude: ev.amplitude,
            messages: ev.messages,
            scenes: ev.scenes,
        })
    }

    fn train_mode_return(&self, episodes: usize, rng: &mut Rng) -> Result<f64> {
        Ok(self.play_mode(episodes, rng, 0, UnitMode::Train)?.mean_return)
    }

    fn gradient_diagnostics(
        &self,
        rng: &mut Rng,
    ) -> Result<Option<crate::communication::diagnostics::GradientDiagnostics>> {
        self.probe_gradients(rng)
    }

    fn comm_metrics(&self, rng: &mut Rng) -> Result<CommMetrics> {
        self.measure_comm(rng)
    }

    fn protocol(&self, episodes: usize, rng: &mut Rng) -> Result<Protocol> {
        let ev = self.play(episodes, rng, 0)?;
        Ok(Protocol {
            mean_return: ev.mean_return,
            sent: ev.sent_codes,
            received: ev.received_codes,
        })
    }

    fn save(&self, path: &std::path::Path) -> Result<()> {
        crate::io::write_json(
            path,
            &SavedSlRun {
                format: SAVED_FORMAT,
                task: Some(TaskKind::SpeakerListener),
                setup: self.setup.clone(),
                train: (*self.cfg).clone(),
                unit: self.unit.kind(),
                seed: self.seed,
                iterations: self.iteration,
                speaker: self.c.net.to_saved(),
                listener: self.a.net.to_saved(),
            },
        )
    }

    /// The no-communication baseline's channel stays cut.
    fn set_channel(&mut self, channel: Channel) -> Result<()> {
        self.setup.channel = super::agent::channel_for(self.unit.kind(), channel, self.setup.bits)?;
        Ok(())
    }
}

impl Task for SlSetup {
    fn cost_per_iteration(&self, train: &TrainConfig) -> f64 {
        // Speaker: observation -> hidden -> bits; listener: observation and
        // message -> hidden -> hidden -> actions; one replayed batch per step
        // (the rllib regime: four environment steps and a wider head, roughly).
        let (c, a) = (train.c_hidden as f64, train.a_hidden as f64);
        let speaker = (SPEAKER_OBS as f64 + self.bits as f64) * c;
        let listener = (LISTENER_OBS + self.bits) as f64 * a + a * a + a * LISTENER_ACTIONS as f64;
        let regime = match train.regime {
            crate::learning::dqn::Regime::Dial => 1.0,
            crate::learning::dqn::Regime::Rllib => 4.0,
        };
        3.0 * train.batch as f64 * (speaker + listener) * regime
    }

    fn describe(&self) -> String {
        format!(
            "speaker-listener ({:?} integration), {} bits, channel {}",
            self.integration,
            self.bits,
            self.channel.label()
        )
    }

    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "speaker-listener": self })
    }

    fn check(&self) -> Result<()> {
        SlSetup::check(self)
    }

    fn protocol_axes(&self) -> [&'static str; 2] {
        ["goal landmark", "message"]
    }

    fn noisy_channel(&self) -> bool {
        self.channel != Channel::Identity
    }

    fn has_scenes(&self) -> bool {
        true
    }

    fn check_unit(&self, unit: UnitKind, train: &TrainConfig) -> Result<()> {
        super::rial::sender_width(&unit.build(train.unit_params())?, self.bits).map(|_| ())
    }

    fn has_gradient_diagnostics(&self) -> bool {
        true
    }

    fn build(&self, train: &Checked<TrainConfig>, unit: UnitKind, seed: u64) -> Result<Box<dyn Trainer>> {
        Ok(Box::new(SlTrainer::new(self.clone(), train.clone(), unit, seed)?))
    }

    /// Loads a saved run and checks that it is of this setup.
    fn load(&self, path: &std::path::Path) -> Result<Box<dyn Trainer>> {
        let t = SlTrainer::load(path)?;
        let mut want = self.clone();
        want.channel = t.unit.kind().channel(want.channel);
        crate::learning::task::expect_setup(path, &t.setup, &want)?;
        Ok(Box::new(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(channel: Channel) -> SlSetup {
        SlSetup {
            bits: 3,
            channel,
            integration: Integration::V3,
        }
    }

    fn cfg() -> Checked<TrainConfig> {
        TrainConfig {
            learning_starts: 64,
            batch: 16,
            c_hidden: 16,
            a_hidden: 16,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap()
    }

    #[test]
    fn the_speaker_gets_gradient_from_the_listener_and_none_through_a_cut_channel() {
        // RIAL's speaker learns from its own TD loss, not the listener's
        // (rial_speakers_get_no_gradient_from_the_listener).
        for unit in UnitKind::ALL
            .into_iter()
            .filter(|u| !crate::learning::dial::rial::is_rial(*u))
        {
            let mut t = SlTrainer::new(setup(Channel::Identity), cfg(), unit, 1).unwrap();
            for _ in 0..100 {
                t.train_step().unwrap();
            }
            let norm = t.c_net_gradient_norm();
            if unit == UnitKind::NoComm {
                // The no-communication baseline cuts even a perfect channel.
                assert_eq!(norm, 0.0, "{unit}: gradient through the baseline's cut");
            } else {
                assert!(norm > 1e-6, "{unit}: no gradient reaches the speaker");
            }
            let mut t = SlTrainer::new(setup(Channel::Cut), cfg(), unit, 1).unwrap();
            for _ in 0..100 {
                t.train_step().unwrap();
            }
            assert_eq!(t.c_net_gradient_norm(), 0.0, "{unit}: gradient through a cut channel");
        }
    }

    #[test]
    fn rial_speakers_get_no_gradient_from_the_listener() {
        // Two runs of one seed, the second's listener perturbed before the
        // same replayed update: its loss changes, and so does DIAL's speaker
        // gradient (STE, the control), but not RIAL's.
        for (unit, moves) in [(UnitKind::Rial, false), (UnitKind::Ste, true)] {
            let run = || {
                let mut t = SlTrainer::new(setup(Channel::Identity), cfg(), unit, 4).unwrap();
                for _ in 0..100 {
                    t.train_step().unwrap();
                }
                t
            };
            let (mut plain, mut perturbed) = (run(), run());
            let mut noise = rng_from_seed(9);
            perturbed
                .a
                .net
                .params
                .iter_mut()
                .for_each(|p| *p += 0.1 * (noise.random::<f32>() - 0.5));
            let (loss, _) = plain.gradients();
            let (loss_after, _) = perturbed.gradients();
            assert!(
                (loss - loss_after).abs() > 1e-5,
                "{unit}: the listener's loss did not change"
            );
            assert!(
                plain.c.grad.iter().any(|g| *g != 0.0),
                "{unit}: the speaker learns nothing"
            );
            assert_eq!(
                plain.c.grad != perturbed.c.grad,
                moves,
                "{unit}: the speaker's gradient moved: {moves}"
            );
        }
    }

    /// The rllib regime: 4 timesteps and one update per iteration once a
    /// batch is stored, the target networks copied exactly when 8 timesteps
    /// have passed since the last copy (and not in between), and the speaker
    /// still gets the listener's gradient through double-Q, Huber and a
    /// dueling head.
    #[test]
    fn rllib_regime_copies_targets_on_schedule_and_reaches_the_speaker() {
        let mut c = cfg().into_inner();
        c.set_regime(Regime::Rllib);
        // The regime with small networks of ours (its own model is RLlib's 256-wide one).
        c.model = crate::networks::NetModel::Dial;
        c.learning_starts = 32;
        c.target_update_every = 8;
        c.dueling = 16;
        let mut t = SlTrainer::new(setup(Channel::Identity), c.checked().unwrap(), UnitKind::Dru, 2).unwrap();
        let mut updates = 0;
        for it in 1..=40 {
            updates += usize::from(t.train_step().unwrap().is_some());
            assert_eq!(t.timesteps, 4 * it);
            let same = t.c_target.params == t.c.net.params && t.a_target.params == t.a.net.params;
            // The targets start as copies; updates begin at 32 timesteps
            // (iteration 8), and copies follow at 32, 40, 48, ...
            assert_eq!(same, it < 8 || it % 2 == 0, "iteration {it}");
        }
        assert_eq!(updates, 33);
        assert!(t.c_net_gradient_norm() > 1e-6);
    }

    #[test]
    fn saved_runs_load_back_and_other_setups_are_refused() {
        let mut t = SlTrainer::new(setup(Channel::Identity), cfg(), UnitKind::StDru, 5).unwrap();
        for _ in 0..200 {
            t.train_step().unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sl.json");
        t.save(&path).unwrap();
        let back = setup(Channel::Identity).load(&path).unwrap();
        let a = t.protocol(3, &mut rng_from_seed(8)).unwrap();
        let b = back.protocol(3, &mut rng_from_seed(8)).unwrap();
        assert_eq!((a.mean_return, a.sent), (b.mean_return, b.sent));
        let mut other = setup(Channel::Identity);
        other.bits = 2;
        let e = other.load(&path).err().expect("another message size");
        assert!(e.to_string().contains("sl.json"), "{e}");
    }

    #[test]
    fn bad_setups_are_clear_errors() {
        let mut s = setup(Channel::Identity);
        s.bits = 0;
        assert!(SlTrainer::new(s, cfg(), UnitKind::Ste, 0)
            .unwrap_err()
            .to_string()
            .contains("bits"));
        let c = TrainConfig {
            replay: 8,
            batch: 32,
            ..TrainConfig::default()
        };
        let e = c.checked().unwrap_err().to_string();
        assert!(e.contains("replay"), "{e}");
        assert!(Integration::from_name("v5").unwrap_err().to_string().contains("v5"));
    }

    #[test]
    fn evaluation_returns_match_the_environment_scale_and_repeat() {
        let t = SlTrainer::new(setup(Channel::Identity), cfg(), UnitKind::Dru, 2).unwrap();
        let a = t.play(5, &mut rng_from_seed(3), 1).unwrap();
        let b = t.play(5, &mut rng_from_seed(3), 1).unwrap();
        assert_eq!(a.mean_return, b.mean_return);
        assert_eq!(a.scenes.len(), 1);
        assert_eq!(a.scenes[0].path.len(), EPISODE_STEPS + 1);
        assert_eq!(a.sent_codes.iter().sum::<u64>(), (5 * EPISODE_STEPS) as u64);
        // One episode's return is both agents' reward, -|listener - goal|^2 after
        // each step, read off the drawn path: the return's scale and sign.
        let one = t.play(1, &mut rng_from_seed(4), 1).unwrap();
        let sc = &one.scenes[0];
        let goal = sc.landmarks[sc.goal];
        let from_path: f64 = sc.path[1..]
            .iter()
            .map(|p| -2.0 * f64::from((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2)))
            .sum();
        assert!(
            (one.mean_return - from_path).abs() < 1e-4 * from_path.abs().max(1.0),
            "{} vs {from_path}",
            one.mean_return
        );
    }
}
