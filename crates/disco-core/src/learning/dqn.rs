//! The DQN mechanisms of the training regimes, each small enough to test alone:
//! the TD loss (squared error or Huber), double-Q targets, prioritized replay
//! (sum tree, p^alpha sampling, importance weights) and the target-network
//! schedule. The dueling head is a network shape ([`crate::networks::NetSpec`]).
//!
//! Two regimes share them ([`Regime`]). `dial` is DIAL's own training, our
//! default: on the Matrix games one iteration is a fresh batch of episodes and
//! one gradient step, on the speaker-listener one environment step and one
//! update from a uniform replay buffer. `rllib` is RLlib 1.x's DQN as the paper
//! ran it (its defaults of the time, where the paper is silent): every
//! task learns from a prioritized replay buffer, one update of `batch`
//! replayed transitions per `rollout_fragment` sampled environment timesteps,
//! `timesteps_per_iteration` timesteps per iteration, double Q, a dueling head,
//! the Huber loss and a target network copied every 500 timesteps.
//! [`crate::learning::config::TrainConfig::set_regime`] holds those values.

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// How the trainers train (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// DIAL's own: fresh episode batches on the Matrix games, one step per update on the speaker-listener.
    Dial,
    /// RLlib 1.x's DQN: prioritized replay everywhere, one update per rollout fragment.
    Rllib,
}

crate::named::named!(Regime, "regime", [Dial => "dial", Rllib => "rllib"]);

/// The TD loss of one error `q - y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// The squared error `err^2` (gradient `2 err`).
    Mse,
    /// Huber with delta 1 (RLlib's): `err^2 / 2` within 1, `|err| - 1/2` beyond;
    /// its gradient is the error clipped to [-1, 1].
    Huber,
}

crate::named::named!(LossKind, "loss", [Mse => "mse", Huber => "huber"]);

/// The baseline of the score-function (REINFORCE) estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReinforceBaseline {
    /// No baseline: (L - 0) d log p.
    None,
    /// A running mean of the senders' losses.
    Mean,
}

crate::named::named!(ReinforceBaseline, "reinforce-baseline", [None => "none", Mean => "mean"]);

impl LossKind {
    /// The loss of one TD error and its derivative with respect to the error.
    pub fn value_and_grad(self, err: f32) -> (f32, f32) {
        match self {
            LossKind::Mse => (err * err, 2.0 * err),
            LossKind::Huber => {
                if err.abs() <= 1.0 {
                    (0.5 * err * err, err)
                } else {
                    (err.abs() - 0.5, err.signum())
                }
            }
        }
    }
}

/// The bootstrap value of a next state's Q-values: `max_a Q_target(s', a)`, or
/// with double Q (van Hasselt et al. 2016) `Q_target(s', argmax_a Q_online(s', a))`,
/// the first of equal maxima.
pub fn bootstrap_value(q_target_next: &[f32], q_online_next: Option<&[f32]>) -> f32 {
    let chooser = q_online_next.unwrap_or(q_target_next);
    let mut best = 0;
    for (i, &v) in chooser.iter().enumerate() {
        if v > chooser[best] {
            best = i;
        }
    }
    q_target_next[best]
}

/// RLlib's `prioritized_replay_eps`: added to |TD error| so no priority is 0.
pub const PRIORITY_EPS: f64 = 1e-6;

/// Which transitions of a replay buffer an update draws, and their weights.
///
/// Uniform draws `batch` slots with replacement (weights 1), exactly as the
/// dial regime's speaker-listener always did. Prioritized (Schaul et al. 2016,
/// as RLlib 1.x implements it): slot i is drawn with probability
/// `p_i^alpha / sum_j p_j^alpha`, each draw independent; its importance weight
/// is `(N P(i))^-beta` divided by the largest weight any stored slot could get,
/// `(N min_j P(j))^-beta`, so weights lie in (0, 1]. A new slot gets the
/// largest priority seen so far (1 at first); after an update each drawn slot's
/// priority becomes `|TD error| + 1e-6`.
#[derive(Debug, Clone)]
pub enum ReplaySampler {
    /// Uniform with replacement.
    Uniform,
    /// Proportional prioritized replay.
    Prioritized(SumTree),
}

impl ReplaySampler {
    /// A sampler for a buffer of `capacity` slots: prioritized when `alpha > 0`.
    pub fn new(capacity: usize, alpha: f32, beta: f32) -> Self {
        if alpha > 0.0 {
            ReplaySampler::Prioritized(SumTree::new(capacity, f64::from(alpha), f64::from(beta)))
        } else {
            ReplaySampler::Uniform
        }
    }

    /// Slot `slot` was just written.
    pub fn stored(&mut self, slot: usize) {
        if let ReplaySampler::Prioritized(t) = self {
            let p = t.max_priority;
            t.set(slot, p.powf(t.alpha));
        }
    }

    /// Draws `batch` slots of the `len` stored ones: (slots, importance weights).
    pub fn sample(&self, len: usize, batch: usize, rng: &mut Rng) -> (Vec<usize>, Vec<f32>) {
        match self {
            ReplaySampler::Uniform => ((0..batch).map(|_| rng.random_range(0..len)).collect(), vec![1.0; batch]),
            ReplaySampler::Prioritized(t) => t.sample(len, batch, rng),
        }
    }

    /// New priorities `|td| + eps` for the drawn slots (uniform: nothing to do).
    pub fn update(&mut self, slots: &[usize], td_abs: &[f64]) {
        if let ReplaySampler::Prioritized(t) = self {
            for (&s, &d) in slots.iter().zip(td_abs) {
                let p = d + PRIORITY_EPS;
                t.max_priority = t.max_priority.max(p);
                t.set(s, p.powf(t.alpha));
            }
        }
    }
}

/// A sum tree and a min tree over `p^alpha` of every slot (f64).
#[derive(Debug, Clone)]
pub struct SumTree {
    leaves: usize,
    sum: Vec<f64>,
    min: Vec<f64>,
    alpha: f64,
    beta: f64,
    max_priority: f64,
}

impl SumTree {
    fn new(capacity: usize, alpha: f64, beta: f64) -> Self {
        let leaves = capacity.max(1).next_power_of_two();
        Self {
            leaves,
            sum: vec![0.0; 2 * leaves],
            min: vec![f64::INFINITY; 2 * leaves],
            alpha,
            beta,
            max_priority: 1.0,
        }
    }

    fn set(&mut self, slot: usize, value: f64) {
        let mut i = slot + self.leaves;
        self.sum[i] = value;
        self.min[i] = value;
        while i > 1 {
            i /= 2;
            self.sum[i] = self.sum[2 * i] + self.sum[2 * i + 1];
            self.min[i] = self.min[2 * i].min(self.min[2 * i + 1]);
        }
    }

    /// The total of `p^alpha` over every stored slot.
    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// `p^alpha` of one slot.
    pub fn value(&self, slot: usize) -> f64 {
        self.sum[slot + self.leaves]
    }

    /// The slot whose prefix-sum interval holds `mass` (in [0, total)).
    fn find(&self, mut mass: f64) -> usize {
        let mut i = 1;
        while i < self.leaves {
            if mass < self.sum[2 * i] {
                i *= 2;
            } else {
                mass -= self.sum[2 * i];
                i = 2 * i + 1;
            }
        }
        i - self.leaves
    }

    fn sample(&self, len: usize, batch: usize, rng: &mut Rng) -> (Vec<usize>, Vec<f32>) {
        let total = self.total();
        let n = len as f64;
        let max_weight = (self.min[1] / total * n).powf(-self.beta);
        let mut slots = Vec::with_capacity(batch);
        let mut weights = Vec::with_capacity(batch);
        for _ in 0..batch {
            let mass = rng.random::<f64>() * total;
            // Rounding can put the mass at the very end: stay on a stored slot.
            let s = self.find(mass).min(len - 1);
            let p = self.value(s) / total;
            slots.push(s);
            weights.push(((p * n).powf(-self.beta) / max_weight) as f32);
        }
        (slots, weights)
    }
}

/// When the target networks follow the online ones: a soft update with
/// `tau` after every update (the paper's Eq. 3), or with `every > 0` a copy
/// once `every` environment timesteps have passed since the last copy (RLlib).
#[derive(Debug, Clone)]
pub struct TargetSchedule {
    every: usize,
    tau: f32,
    last_copy: usize,
}

/// What to do to the target networks after an update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetUpdate {
    /// Nothing yet.
    Keep,
    /// theta_target <- tau theta + (1 - tau) theta_target.
    Soft(f32),
    /// theta_target <- theta.
    Copy,
}

impl TargetSchedule {
    /// The schedule of `every` timesteps (0: soft with `tau`).
    pub fn new(every: usize, tau: f32) -> Self {
        Self {
            every,
            tau,
            last_copy: 0,
        }
    }

    /// After an update at `timesteps` sampled environment timesteps.
    pub fn after_update(&mut self, timesteps: usize) -> TargetUpdate {
        if self.every == 0 {
            return TargetUpdate::Soft(self.tau);
        }
        if timesteps - self.last_copy >= self.every {
            self.last_copy = timesteps;
            TargetUpdate::Copy
        } else {
            TargetUpdate::Keep
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_from_seed;

    /// Huber's gradient is the error clipped at 1, and its value is continuous
    /// there; squared error's gradient is 2 err. Both against central differences.
    #[test]
    fn huber_gradient_is_clipped_at_one() {
        for err in [-3.0f32, -1.0, -0.4, 0.0, 0.3, 0.999, 1.5, 10.0] {
            let (_, g) = LossKind::Huber.value_and_grad(err);
            assert_eq!(g, err.clamp(-1.0, 1.0), "err {err}");
            for kind in [LossKind::Huber, LossKind::Mse] {
                let h = 1e-3f32;
                if kind == LossKind::Huber && (err.abs() - 1.0).abs() < 2.0 * h {
                    continue;
                }
                let fd = (kind.value_and_grad(err + h).0 - kind.value_and_grad(err - h).0) / (2.0 * h);
                let g = kind.value_and_grad(err).1;
                assert!((fd - g).abs() < 1e-2 * (1.0 + g.abs()), "{kind:?} {err}: {g} vs {fd}");
            }
        }
        let (a, _) = LossKind::Huber.value_and_grad(1.0);
        let (b, _) = LossKind::Huber.value_and_grad(1.0 + 1e-6);
        assert!((a - b).abs() < 1e-5);
    }

    /// Double Q picks the action with the online net and values it with the
    /// target net; plain DQN takes the target net's own maximum.
    #[test]
    fn double_q_uses_the_online_argmax_and_the_target_value() {
        let target = [1.0, 5.0, 2.0];
        let online = [3.0, 0.0, 4.0];
        assert_eq!(bootstrap_value(&target, Some(&online)), 2.0);
        assert_eq!(bootstrap_value(&target, None), 5.0);
        // Ties go to the first maximum.
        assert_eq!(bootstrap_value(&target, Some(&[1.0, 1.0, 0.0])), 1.0);
    }

    /// Draws follow p^alpha / sum p^alpha: with priorities 1, 2, 3, 4 and
    /// alpha 0.6 the probabilities are 0.1384, 0.2099, 0.2676, 0.3181 (rounded);
    /// over 40,000 draws each share's standard error is below 0.0024, and we
    /// allow 4 of them (0.0095). The importance weights are (N P(i))^-beta over
    /// the largest, (N min P)^-beta: exactly (P(i) / P(0))^-beta here.
    #[test]
    fn prioritized_sampling_follows_p_to_the_alpha_with_importance_weights() {
        let (alpha, beta) = (f64::from(0.6f32), f64::from(0.4f32));
        let mut s = ReplaySampler::new(6, 0.6, 0.4);
        for slot in 0..4 {
            s.stored(slot);
        }
        // |td| + 1e-6 = 1, 2, 3, 4.
        s.update(&[0, 1, 2, 3], &[1.0 - 1e-6, 2.0 - 1e-6, 3.0 - 1e-6, 4.0 - 1e-6]);
        let pa: Vec<f64> = (1..=4).map(|p| (p as f64).powf(alpha)).collect();
        let total: f64 = pa.iter().sum();
        let probs: Vec<f64> = pa.iter().map(|v| v / total).collect();
        let draws = 40_000;
        let (slots, weights) = s.sample(4, draws, &mut rng_from_seed(7));
        let mut counts = [0usize; 4];
        for (&slot, &w) in slots.iter().zip(&weights) {
            counts[slot] += 1;
            let want = (probs[slot] / probs[0]).powf(-beta);
            assert!((f64::from(w) - want).abs() < 1e-5, "slot {slot}: {w} vs {want}");
        }
        for (i, &c) in counts.iter().enumerate() {
            let share = c as f64 / draws as f64;
            let se = (probs[i] * (1.0 - probs[i]) / draws as f64).sqrt();
            assert!((share - probs[i]).abs() < 4.0 * se, "slot {i}: {share} vs {}", probs[i]);
        }
        assert!(weights.iter().all(|&w| w > 0.0 && w <= 1.0));
        // A new slot starts at the largest priority seen (4).
        s.stored(4);
        if let ReplaySampler::Prioritized(t) = &s {
            assert!((t.value(4) - 4f64.powf(alpha)).abs() < 1e-9);
        }
        // Uniform: weights 1, slots in range.
        let (slots, weights) = ReplaySampler::Uniform.sample(3, 100, &mut rng_from_seed(1));
        assert!(slots.iter().all(|&s| s < 3) && weights.iter().all(|&w| w == 1.0));
    }

    #[test]
    fn target_schedule_copies_every_n_timesteps_or_updates_softly() {
        let mut soft = TargetSchedule::new(0, 0.01);
        assert_eq!(soft.after_update(4), TargetUpdate::Soft(0.01));
        let mut hard = TargetSchedule::new(500, 0.01);
        let copies: Vec<usize> = (1..=400)
            .map(|u| u * 4)
            .filter(|&t| hard.after_update(t) == TargetUpdate::Copy)
            .collect();
        assert_eq!(copies, vec![500, 1000, 1500]);
    }
}
