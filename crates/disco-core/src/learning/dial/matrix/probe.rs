//! The Matrix games' gradient diagnostics ([`crate::communication::diagnostics`]): each
//! unit's estimate of dJ/dx against the exact gradient, on a fixed probe batch.
//!
//! The probe is `grad_probe_episodes` episodes drawn from a stream of the
//! run's seed of its own (`gradient-probe`), the same batch at every
//! evaluation. Its context is held fixed: every sender's evaluation-mode
//! (hard) message, each copy passed once through the channel, and every
//! receiver's greedy action on what it heard, the target being the team
//! reward of those actions (one-step episodes do not bootstrap). For each
//! sender in turn, only its own message varies:
//! - exactly: every one of its 2^bits messages at each of its N - 1
//!   receivers, each copy's corruption averaged exactly
//!   ([`Channel::expected_over_outcomes`]), gives L at every message, and
//!   [`crate::communication::diagnostics::exact_gradient`] its dJ/dx;
//! - estimated: `grad_draws` training-mode draws of the unit (noise and
//!   relaxation, a fresh channel draw per copy), each backpropagated through
//!   the receivers' A-Net, the channel and the unit as training does.
//!
//! The draws take the run's `gradient` stream, so no other number changes.

use super::*;
use crate::communication::diagnostics::{
    estimated_gradients, exact_sender_gradient, summarize, BitLaw, GradientDiagnostics, Heard,
};

/// The probe batch's fixed context.
struct Probe {
    /// Every row's number (rows: episode-major, then agent).
    numbers: Vec<usize>,
    /// The C-Net's logits, one row per sender.
    x: Array2<f32>,
    /// What each row received from the others (hard messages, one channel draw).
    received: Array2<f32>,
    /// Each row's greedy action on that.
    actions: Vec<usize>,
    /// Each row's target: its episode's team reward.
    targets: Vec<f32>,
}

impl MatrixTrainer {
    /// The gradient diagnostics at the current networks (module doc);
    /// `None` for the baselines and when switched off (`--grad-probe-episodes 0`).
    pub fn probe_gradients(&self, rng: &mut Rng) -> Option<GradientDiagnostics> {
        let law = BitLaw::of(
            self.unit.kind(),
            self.cfg.unit_params_at(self.iteration.saturating_sub(1)),
        )?;
        let episodes = self.cfg.grad_probe_episodes;
        if episodes == 0 {
            return None;
        }
        let (n, bits, draws) = (self.setup.agents, self.setup.bits, self.cfg.grad_draws);
        let probe = self.probe(episodes, rng);
        let senders = episodes * n;
        let mut exact = Vec::with_capacity(senders * bits);
        let mut estimates = Array2::zeros((draws, senders * bits));
        for s in 0..senders {
            exact.extend(self.exact_sender_gradient(&probe, law, s)?);
            let g = self.estimated_sender_gradients(&probe, s, draws, rng);
            estimates
                .slice_mut(ndarray::s![.., s * bits..(s + 1) * bits])
                .assign(&g.mapv(f64::from));
        }
        Some(summarize(&exact, &estimates, senders))
    }

    /// Draws the probe batch (its own fixed stream) and its fixed context (`rng`).
    fn probe(&self, episodes: usize, rng: &mut Rng) -> Probe {
        let (n, bits) = (self.setup.agents, self.setup.bits);
        let mut numbers = vec![0usize; episodes * n];
        let mut batch_rng = rng_from_seed(derive_seed(self.seed, &["gradient-probe"]));
        for ep in numbers.chunks_exact_mut(n) {
            MatrixGame::sample_into(n, self.setup.numbers, &mut batch_rng, ep);
        }
        let x = self.c.net.predict(Obs::Index(numbers.clone()), None);
        let hard = self.unit.forward_eval(x.view(), rng);
        let sent = gather_received(hard.view(), &receive_table(episodes, n), n - 1);
        let (received, _) = self.setup.channel.forward(sent.view(), bits, rng);
        let q = self.a.net.predict(Obs::Index(numbers.clone()), Some(received.clone()));
        let actions: Vec<usize> = (0..numbers.len()).map(|r| greedy(q.view(), r)).collect();
        let mut rewards = vec![0.0f32; n];
        let mut targets = Vec::with_capacity(numbers.len());
        for (ns, acts) in numbers.chunks_exact(n).zip(actions.chunks_exact(n)) {
            MatrixGame::rewards_into(ns, acts, &mut rewards);
            let team: f32 = rewards.iter().sum();
            targets.extend(std::iter::repeat_n(team, n));
        }
        Probe {
            numbers,
            x,
            received,
            actions,
            targets,
        }
    }

    /// Sender `s`'s receivers: (their row, the slot in which they hear `s`).
    fn receivers_of(&self, s: usize) -> Vec<(usize, usize)> {
        let n = self.setup.agents;
        let (episode, j) = (s / n, s % n);
        (0..n)
            .filter(|&i| i != j)
            .map(|i| (episode * n + i, if j < i { j } else { j - 1 }))
            .collect()
    }

    /// The receivers' inputs with sender `s`'s copy replaced: `copies[k]`
    /// at receiver r, for every receiver and copy (rows receiver-major).
    fn inputs_with(&self, probe: &Probe, s: usize, copies: ArrayView2<f32>) -> (Vec<usize>, Array2<f32>) {
        let bits = self.setup.bits;
        let receivers = self.receivers_of(s);
        let k = copies.nrows() / receivers.len();
        let mut numbers = Vec::with_capacity(copies.nrows());
        let mut inputs = Array2::zeros((copies.nrows(), probe.received.ncols()));
        for (ri, &(r, slot)) in receivers.iter().enumerate() {
            for c in 0..k {
                let row = ri * k + c;
                numbers.push(probe.numbers[r]);
                let mut input = inputs.row_mut(row);
                input.assign(&probe.received.row(r));
                input
                    .slice_mut(ndarray::s![slot * bits..(slot + 1) * bits])
                    .assign(&copies.row(row));
            }
        }
        (numbers, inputs)
    }

    /// dJ/dx of sender `s`, exactly: L at each of its messages, summed over its
    /// receivers, each copy's corruption averaged exactly.
    fn exact_sender_gradient(&self, probe: &Probe, law: BitLaw, s: usize) -> Option<Vec<f64>> {
        let receivers = self.receivers_of(s);
        let m = 1usize << self.setup.bits;
        let x = probe.x.row(s).to_vec();
        exact_sender_gradient(law, &self.setup.channel, &x, receivers.len(), |heard| {
            let q = self.a.net.forward_from_first(self.with_each_copy(probe, s, heard).0);
            (0..heard.nrows())
                .map(|row| {
                    let r = receivers[row / m].0;
                    let err = q[[row, probe.actions[r]]] - probe.targets[r];
                    f64::from(self.cfg.loss.value_and_grad(err).0)
                })
                .collect()
        })
    }

    /// `draws` estimates of sender `s`'s dJ/dx as training makes them
    /// (one row each): the unit in training mode, a channel draw per copy,
    /// backward through the receivers' A-Net, the channel and the unit (the
    /// A-Net from its first pre-activation, linear in the message).
    fn estimated_sender_gradients(&self, probe: &Probe, s: usize, draws: usize, rng: &mut Rng) -> Array2<f32> {
        let receivers = self.receivers_of(s);
        let x = probe.x.slice(ndarray::s![s..s + 1, ..]);
        let path = (&self.unit, &self.setup.channel);
        let baseline = self.baseline.get(self.cfg.reinforce_baseline);
        estimated_gradients(path.0, path.1, x, (draws, receivers.len()), (rng, baseline), |heard| {
            let (z, slots) = self.with_each_copy(probe, s, heard);
            let mut loss = vec![0.0f64; heard.nrows()];
            let dz = self.a.net.backward_to_first(z, |q| {
                let mut dq = Array2::zeros(q.raw_dim());
                for row in 0..heard.nrows() {
                    let r = receivers[row / draws].0;
                    let err = q[[row, probe.actions[r]]] - probe.targets[r];
                    let (l, g) = self.cfg.loss.value_and_grad(err);
                    (loss[row], dq[[row, probe.actions[r]]]) = (f64::from(l), g);
                }
                dq
            });
            let mut d_heard = Array2::zeros(heard.raw_dim());
            for (ri, w_slot) in slots.iter().enumerate() {
                let rows = ri * draws..(ri + 1) * draws;
                d_heard
                    .slice_mut(ndarray::s![rows.clone(), ..])
                    .assign(&dz.slice(ndarray::s![rows, ..]).dot(&w_slot.t()));
            }
            Heard { d: d_heard, loss }
        })
    }

    /// The receivers' first pre-activations with sender `s`'s copy replaced
    /// by each row of `heard` (receiver-major, equal blocks), and each
    /// receiver's block of the message weights that its slot of `s` meets.
    /// The A-Net's first layer is linear in the message, so each receiver's
    /// pre-activation is computed once with that slot silent and every
    /// copy's contribution added to it.
    fn with_each_copy(&self, probe: &Probe, s: usize, heard: ArrayView2<f32>) -> (Array2<f32>, Vec<Array2<f32>>) {
        let bits = self.setup.bits;
        let receivers = self.receivers_of(s);
        let per = heard.nrows() / receivers.len();
        let w = self.a.net.message_weights().expect("the A-Net hears messages");
        let silent = Array2::zeros((receivers.len(), bits));
        let (numbers, inputs) = self.inputs_with(probe, s, silent.view());
        let base = self.a.net.first_preactivation(Obs::Index(numbers), Some(inputs));
        let mut z = Array2::zeros((heard.nrows(), base.ncols()));
        let mut slots = Vec::with_capacity(receivers.len());
        for (ri, &(_, slot)) in receivers.iter().enumerate() {
            let rows = ri * per..(ri + 1) * per;
            let w_slot = w.slice(ndarray::s![slot * bits..(slot + 1) * bits, ..]).to_owned();
            let mut block = z.slice_mut(ndarray::s![rows.clone(), ..]);
            block.assign(&heard.slice(ndarray::s![rows, ..]).dot(&w_slot));
            block += &base.row(ri);
            slots.push(w_slot);
        }
        (z, slots)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::task::train_run;

    fn setup(channel: Channel) -> MatrixSetup {
        MatrixSetup {
            agents: 3,
            numbers: 4,
            bits: 3,
            channel,
        }
    }

    fn cfg(probe: usize) -> Checked<TrainConfig> {
        TrainConfig {
            c_hidden: 8,
            a_hidden: 8,
            batch: 4,
            iterations: 60,
            eval_every: 20,
            eval_episodes: 8,
            grad_probe_episodes: probe,
            grad_draws: 8,
            ..TrainConfig::default()
        }
        .checked()
        .unwrap()
    }

    /// A trainer a few hundred iterations in, so the logits are not all near 0.
    fn trained(unit: UnitKind, channel: Channel) -> MatrixTrainer {
        let mut t = MatrixTrainer::new(setup(channel), cfg(1), unit, 11).unwrap();
        for _ in 0..300 {
            t.train_step();
        }
        t
    }

    /// The exact gradient against an independent, unbiased estimate of it:
    /// the score function sum_m L(m) d log p(m | x) / dx over hard messages
    /// drawn from the law (ST-DRU's forward is a threshold of x + N(0,
    /// sigma^2), GS's evaluation forward a Gumbel max: exactly the laws'
    /// draws), the channel sampled per copy instead of averaged. Every
    /// coordinate within 5 standard errors, on a noisy channel.
    #[test]
    fn exact_gradient_agrees_with_a_score_function_estimate() {
        let channel = Channel::BitFlip { p: 0.3, k: 1 };
        for unit in [UnitKind::StDru, UnitKind::Gs] {
            let t = trained(unit, channel);
            let law = BitLaw::of(unit, t.cfg.unit_params()).unwrap();
            let mut rng = rng_from_seed(5);
            let probe = t.probe(1, &mut rng);
            let bits = t.setup.bits;
            for s in 0..3 {
                let exact = t.exact_sender_gradient(&probe, law, s).unwrap();
                let draws = 20_000;
                let x = probe.x.row(s).to_vec();
                let logits = Array2::from_shape_fn((draws, bits), |(_, b)| x[b]);
                let hard = match unit {
                    UnitKind::StDru => t.unit.forward_train(logits.view(), &mut rng).0,
                    _ => t.unit.forward_eval(logits.view(), &mut rng),
                };
                let receivers = t.receivers_of(s).len();
                let sent = ndarray::concatenate(ndarray::Axis(0), &vec![hard.view(); receivers]).unwrap();
                let (heard, _) = channel.forward(sent.view(), bits, &mut rng);
                let (numbers, inputs) = t.inputs_with(&probe, s, heard.view());
                let q = t.a.net.predict(Obs::Index(numbers), Some(inputs));
                let receivers = t.receivers_of(s);
                let losses: Vec<f64> = (0..draws)
                    .map(|d| {
                        receivers
                            .iter()
                            .enumerate()
                            .map(|(ri, &(r, _))| {
                                let err = q[[ri * draws + d, probe.actions[r]]] - probe.targets[r];
                                f64::from(t.cfg.loss.value_and_grad(err).0)
                            })
                            .sum()
                    })
                    .collect();
                let what = format!("{unit:?} sender {s}");
                crate::communication::diagnostics::assert_score_function_agrees(
                    law,
                    &x,
                    hard.view(),
                    &losses,
                    &exact,
                    &what,
                );
            }
        }
    }

    /// STE's estimate is deterministic (no variance); the DRU's is not; the
    /// baselines have none; a seed repeats its diagnostics exactly.
    #[test]
    fn diagnostics_per_unit_are_what_their_estimators_are() {
        let ste = trained(UnitKind::Ste, Channel::Identity)
            .probe_gradients(&mut rng_from_seed(1))
            .unwrap();
        assert_eq!(ste.variance, 0.0);
        assert!(ste.cosine.abs() <= 1.0 + 1e-12 && ste.norm > 0.0);
        let dru = trained(UnitKind::Dru, Channel::Identity);
        let a = dru.probe_gradients(&mut rng_from_seed(2)).unwrap();
        assert!(a.variance > 0.0 && a.bias >= 0.0, "{a:?}");
        assert_eq!(Some(a), dru.probe_gradients(&mut rng_from_seed(2)));
        for unit in UnitKind::BASELINES {
            assert!(trained(unit, Channel::Identity)
                .probe_gradients(&mut rng_from_seed(1))
                .is_none());
        }
    }

    /// Measuring draws from streams of its own: with the diagnostics on or
    /// off, and the train-mode return beside them, every other column of
    /// every point is the same; off, the gradient columns are NaN.
    #[test]
    fn the_diagnostics_change_no_other_number() {
        let task = setup(Channel::BitFlip { p: 0.2, k: 1 });
        let run = |probe| {
            train_run(&task, &cfg(probe), UnitKind::Dru, 3, 5e-5, |_, _| Ok(()))
                .unwrap()
                .points
        };
        let (on, off) = (run(1), run(0));
        assert_eq!(on.len(), 3);
        for (a, b) in on.iter().zip(&off) {
            assert!(a.grad_cosine.is_finite() && b.grad_cosine.is_nan() && b.grad_variance.is_nan());
            let strip = |p: &crate::schema::EvalPoint| crate::schema::EvalPoint {
                grad_cosine: 0.0,
                grad_bias: 0.0,
                grad_variance: 0.0,
                grad_norm: 0.0,
                ..p.clone()
            };
            assert_eq!(strip(a), strip(b));
            assert!(
                (0.0..=3.0).contains(&a.eval_train_mode_return),
                "a team return of 3 agents"
            );
        }
    }

    /// REINFORCE with the log-probability of the other bit: a deliberately
    /// wrong score, (1 - m) - sigmoid(x).
    #[derive(Debug)]
    struct OtherBit;

    impl crate::communication::units::Discretizer for OtherBit {
        fn draw_noise(&self, rng: &mut Rng) -> f32 {
            RIGHT.draw_noise(rng)
        }
        fn train(&self, x: f32, noise: f32) -> (f32, f32) {
            let (m, score) = RIGHT.train(x, noise);
            (m, score + 1.0 - 2.0 * m)
        }
        fn soft(&self, x: f32, noise: f32) -> f32 {
            RIGHT.soft(x, noise)
        }
        fn eval(&self, x: f32, rng: &mut Rng) -> f32 {
            RIGHT.eval(x, rng)
        }
        fn hard_law(&self, params: crate::communication::units::UnitParams) -> Option<BitLaw> {
            RIGHT.hard_law(params)
        }
        fn estimator(&self) -> crate::communication::units::Estimator {
            RIGHT.estimator()
        }
    }

    const RIGHT: crate::communication::units::Reinforce = crate::communication::units::Reinforce { sample_eval: false };

    /// The score-function estimate of dJ/dx is unbiased: over 20,000 draws
    /// its mean is the enumerated exact gradient within 5 standard errors
    /// (from the draws' own variance) at every sender's every bit (9 tests:
    /// a false alarm has probability below 1e-5); with the other bit's
    /// log-probability in its place, the same test fails.
    #[test]
    fn the_score_function_estimate_is_unbiased_and_a_wrong_log_probability_is_not() {
        use crate::communication::units::Discretizer as _;
        let mut t = trained(UnitKind::Reinforce, Channel::Identity);
        let law = BitLaw::of(UnitKind::Reinforce, t.cfg.unit_params()).unwrap();
        assert_eq!(law, BitLaw::Logistic);
        let probe = t.probe(1, &mut rng_from_seed(5));
        let worst = |t: &MatrixTrainer| -> f64 {
            let mut rng = rng_from_seed(6);
            let mut worst = 0.0f64;
            for s in 0..3 {
                let exact = t.exact_sender_gradient(&probe, law, s).unwrap();
                let g = t.estimated_sender_gradients(&probe, s, 20_000, &mut rng);
                for (b, &e) in exact.iter().enumerate() {
                    let col = g.column(b).mapv(f64::from);
                    let se = (col.var(1.0) / col.len() as f64).sqrt();
                    let z = (col.mean().unwrap() - e).abs() / se;
                    assert!(se > 0.0 && z.is_finite(), "sender {s} bit {b}: se {se}");
                    worst = worst.max(z);
                }
            }
            worst
        };
        let right = worst(&t);
        assert!(right < 5.0, "the estimate is {right:.1} standard errors off");
        assert_eq!(RIGHT.estimator(), crate::communication::units::Estimator::ScoreFunction);
        t.unit = DiscretizationUnit::with_discretizer(UnitKind::Reinforce, Box::new(OtherBit));
        let wrong = worst(&t);
        assert!(
            wrong > 5.0,
            "a wrong log-probability passed ({wrong:.1} standard errors)"
        );
    }
}
