//! The speaker-listener's gradient diagnostics ([`crate::communication::diagnostics`]):
//! the unit's estimate of dJ/dx against the exact gradient, on a fixed probe
//! of transitions.
//!
//! The probe is every [`PROBE_STRIDE`]-th step (0, 5, ..., 20) of
//! `grad_probe_episodes` episodes of 25 steps played with uniformly random
//! listener actions from a stream of the run's seed of its own
//! (`gradient-probe`): the same transitions at every evaluation (a fifth of
//! the steps keeps the diagnostics' cost near a tenth of training at the
//! speaker-listener's evaluation every 50 iterations). Each probed
//! step's speaker message is one sender with one receiver (the listener of
//! that step). Its loss is the TD error the update differentiates, Q(l,
//! m)[a] - y, with the target y = r + gamma * Q_target(l', m') held fixed at
//! each evaluation: the target networks' value of the next step with its
//! message in evaluation mode through one channel draw (training draws it in
//! training mode; the target is not differentiated either way), double-Q as
//! configured. The listener hears a 3-bit message, so all 8 are enumerated.

use super::*;
use crate::communication::diagnostics::{
    estimated_gradients, every_message, exact_from_losses, summarize, BitLaw, GradientDiagnostics, Heard,
};

/// Every how many steps of a probe episode a transition is probed.
pub const PROBE_STRIDE: usize = 5;

/// The probe's transitions and, at the current networks, their fixed parts.
struct Probe {
    listener: Array2<f32>,
    actions: Vec<usize>,
    targets: Vec<f32>,
    /// The speaker's logits per transition.
    x: Array2<f32>,
}

impl SlTrainer {
    /// The gradient diagnostics at the current networks (module doc); `None`
    /// for the baselines and when switched off.
    pub fn probe_gradients(&self, rng: &mut Rng) -> Result<Option<GradientDiagnostics>> {
        let Some(law) = BitLaw::of(
            self.unit.kind(),
            self.cfg.unit_params_at(self.iteration.saturating_sub(1)),
        ) else {
            return Ok(None);
        };
        if self.cfg.grad_probe_episodes == 0 {
            return Ok(None);
        }
        let probe = self.probe(rng)?;
        let (senders, bits, draws) = (probe.actions.len(), self.setup.bits, self.cfg.grad_draws);
        // Exactly: every message at every transition, in one batch.
        let m = 1usize << bits;
        let every = every_message(bits);
        let heard = Array2::from_shape_fn((senders * m, bits), |(r, b)| every[[r % m, b]]);
        let q = self.listener_q(&probe, m, heard.view());
        let mut exact = Vec::with_capacity(senders * bits);
        for i in 0..senders {
            let losses: Vec<f64> = (i * m..(i + 1) * m)
                .map(|r| self.td_loss(q[[r, probe.actions[i]]] - probe.targets[i]).0)
                .collect();
            let x = probe.x.row(i).to_vec();
            let Some(g) = exact_from_losses(law, &self.setup.channel, &x, &losses) else {
                return Ok(None);
            };
            exact.extend(g);
        }
        // As training estimates it: `draws` per transition, in one batch.
        let est = estimated_gradients(
            &self.unit,
            &self.setup.channel,
            probe.x.view(),
            (draws, 1),
            (rng, self.baseline.get(self.cfg.reinforce_baseline)),
            |heard| {
                let mut cache = NetCache::default();
                let l = self.listener_rows(&probe, draws);
                let q = self.a.net.forward_in(ObsRef::Dense(l.view()), Some(heard), &mut cache);
                let mut dq = Array2::zeros(q.raw_dim());
                let mut loss = vec![0.0f64; heard.nrows()];
                for r in 0..heard.nrows() {
                    let i = r / draws;
                    let (v, g) = self.td_loss(q[[r, probe.actions[i]]] - probe.targets[i]);
                    (loss[r], dq[[r, probe.actions[i]]]) = (v, g);
                }
                let mut scratch = self.a.net.zero_grad();
                let d = self
                    .a
                    .net
                    .backward_in(&mut cache, dq.view(), &mut scratch, true)
                    .expect("the listener hears a message")
                    .clone();
                Heard { d, loss }
            },
        );
        let estimates = Array2::from_shape_fn((draws, senders * bits), |(d, c)| {
            f64::from(est[[(c / bits) * draws + d, c % bits]])
        });
        Ok(Some(summarize(&exact, &estimates, senders)))
    }

    /// The squared (or Huber) TD error and its derivative.
    fn td_loss(&self, err: f32) -> (f64, f32) {
        let (l, g) = self.cfg.loss.value_and_grad(err);
        (f64::from(l), g)
    }

    /// Every transition's listener observation, `n` times each (transition-major).
    fn listener_rows(&self, probe: &Probe, n: usize) -> Array2<f32> {
        let l = &probe.listener;
        Array2::from_shape_fn((l.nrows() * n, l.ncols()), |(r, c)| l[[r / n, c]])
    }

    /// The listener's Q-values at every transition hearing, `n` rows per
    /// transition (transition-major), the rows of `heard`.
    fn listener_q(&self, probe: &Probe, n: usize, heard: ArrayView2<f32>) -> Array2<f32> {
        self.a
            .net
            .predict(Obs::Dense(self.listener_rows(probe, n)), Some(heard.to_owned()))
    }

    /// Plays the probe's episodes (their own fixed stream) and fixes their
    /// targets at the current networks (`rng`: the channel and GS draws).
    fn probe(&self, rng: &mut Rng) -> Result<Probe> {
        let mut batch_rng = rng_from_seed(derive_seed(self.seed, &["gradient-probe"]));
        let mut env = SpeakerListener::new(self.setup.integration);
        let (mut s, mut l2, mut s2, mut l) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut actions, mut rewards) = (Vec::new(), Vec::new());
        for _ in 0..self.cfg.grad_probe_episodes {
            let (mut so, mut lo) = env.reset_with(&mut batch_rng);
            for step in 0..EPISODE_STEPS {
                let a = batch_rng.random_range(0..LISTENER_ACTIONS);
                let out = env.step(a)?;
                let (before, after) = ((so, lo), (out.speaker_obs, out.listener_obs));
                (so, lo) = after;
                if step % PROBE_STRIDE != 0 {
                    continue;
                }
                let (so, lo) = before;
                s.push(f32s(so));
                l.push(f32s(lo));
                actions.push(a);
                rewards.push((out.rewards[0] + out.rewards[1]) as f32);
                s2.push(f32s(after.0));
                l2.push(f32s(after.1));
            }
        }
        let bits = self.setup.bits;
        let next_message = |c: &Net, rng: &mut Rng| {
            let x = c.predict(Obs::Dense(rows(&s2)), None);
            let m = self.unit.forward_eval(x.view(), rng);
            self.setup.channel.forward(m.view(), bits, rng).0
        };
        let q2 = self
            .a_target
            .predict(Obs::Dense(rows(&l2)), Some(next_message(&self.c_target, rng)));
        let q2_online = self.cfg.double_q.then(|| {
            self.a
                .net
                .predict(Obs::Dense(rows(&l2)), Some(next_message(&self.c.net, rng)))
        });
        let targets = (0..actions.len())
            .map(|i| {
                let online = q2_online.as_ref().map(|q| q.row(i).to_vec());
                let best = bootstrap_value(q2.row(i).as_slice().expect("row-major"), online.as_deref());
                rewards[i] + self.cfg.gamma * best
            })
            .collect();
        Ok(Probe {
            x: self.c.net.predict(Obs::Dense(rows(&s)), None),
            listener: rows(&l),
            actions,
            targets,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trained(unit: UnitKind) -> SlTrainer {
        let cfg = TrainConfig {
            c_hidden: 16,
            a_hidden: 16,
            learning_starts: 64,
            grad_draws: 16,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap();
        let setup = SlSetup {
            bits: 3,
            channel: crate::communication::channel::Channel::Identity,
            integration: crate::environments::Integration::V3,
        };
        let mut t = SlTrainer::new(setup, cfg, unit, 4).unwrap();
        let mut window = TrainWindow::new(5e-5);
        for _ in 0..300 {
            t.train_iteration(&mut window).unwrap();
        }
        t
    }

    /// The exact gradient against the score function's unbiased estimate over
    /// ST-DRU's hard draws (the probit law exactly), per coordinate within 5
    /// standard errors; STE has no variance; the baselines none at all.
    #[test]
    fn speaker_gradient_is_exact_and_the_estimators_are_what_they_are() {
        let t = trained(UnitKind::StDru);
        let law = BitLaw::of(UnitKind::StDru, t.cfg.unit_params()).unwrap();
        let mut rng = rng_from_seed(8);
        let probe = t.probe(&mut rng).unwrap();
        let bits = t.setup.bits;
        let (m, senders) = (1usize << bits, probe.actions.len());
        let every = every_message(bits);
        let all = Array2::from_shape_fn((senders * m, bits), |(r, b)| every[[r % m, b]]);
        let q_all = t.listener_q(&probe, m, all.view());
        let draws = 20_000;
        for i in [0, 2, 4] {
            let x = probe.x.row(i).to_vec();
            let losses: Vec<f64> = (i * m..(i + 1) * m)
                .map(|r| t.td_loss(q_all[[r, probe.actions[i]]] - probe.targets[i]).0)
                .collect();
            let exact = exact_from_losses(law, &t.setup.channel, &x, &losses).unwrap();
            let logits = Array2::from_shape_fn((draws, bits), |(_, b)| x[b]);
            let hard = t.unit.forward_train(logits.view(), &mut rng).0;
            let l = probe.listener.row(i);
            let listener = Array2::from_shape_fn((draws, l.len()), |(_, c)| l[c]);
            let q = t.a.net.predict(Obs::Dense(listener), Some(hard.clone()));
            let losses: Vec<f64> = (0..draws)
                .map(|d| t.td_loss(q[[d, probe.actions[i]]] - probe.targets[i]).0)
                .collect();
            crate::communication::diagnostics::assert_score_function_agrees(
                law,
                &x,
                hard.view(),
                &losses,
                &exact,
                &format!("step {i}"),
            );
        }
        let ste = trained(UnitKind::Ste)
            .probe_gradients(&mut rng_from_seed(1))
            .unwrap()
            .unwrap();
        assert_eq!(ste.variance, 0.0);
        assert!(trained(UnitKind::NoComm)
            .probe_gradients(&mut rng_from_seed(1))
            .unwrap()
            .is_none());
    }
}
