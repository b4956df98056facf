//! Gradient diagnostics: each unit's gradient estimate against the exact
//! gradient of the discrete objective (issue 15, item 1).
//!
//! For one sender's message logits x (one per bit), the discrete objective is
//! J(x) = E_{m ~ p(m | x)} [L(m)]: L is the receivers' loss with every other
//! message held fixed, p the distribution of the unit's *hard* message in
//! training mode, bits independent ([`BitLaw`]):
//! - DRU and ST-DRU threshold x + n, n ~ N(0, sigma^2): P(bit = 1) = Phi(x / sigma);
//! - GS and ST-GS take the Gumbel max: P(bit = 1) = sigmoid(x);
//! - STE's message is deterministic, so its estimate is judged against the
//!   DRU-smoothed J at the same sigma (the smoothing DIAL's noise gives);
//! - the baselines have no discrete objective (the continuous baseline sends
//!   reals, the no-communication baseline nothing): no diagnostics.
//!
//! Since our message spaces are small (4, 8 or 256 messages), dJ/dx is exact:
//! dJ/dx_j = p'_j(x_j) (E[L | b_j = 1] - E[L | b_j = 0]), the expectations over
//! the other bits, from L at every message ([`exact_gradient`]). The unit's
//! estimate is drawn many times ([`summarize`]), and three numbers, all free
//! of the loss's scale, say how it relates to the exact gradient g:
//! - `cosine`: cosine similarity of the mean estimate with g;
//! - `bias`: ||E ĝ - g|| / ||g||, the squared error of the mean estimate less
//!   its sampling part tr(Cov)/K (so K draws of an unbiased estimator read ~0);
//! - `variance`: tr Cov(ĝ) / ||g||^2, one draw's variance relative to the signal.

use ndarray::{Array2, ArrayView2};

use crate::communication::channel::Channel;
pub use crate::communication::units::BitLaw;
use crate::communication::units::{DiscretizationUnit, Estimator};
use crate::rng::Rng;

/// dJ/dx for one sender: `x` its logits (bits, most significant first, as
/// [`crate::communication::message::message_index`] reads messages), `loss[m]` the loss at
/// message index m (all 2^bits of them).
pub fn exact_gradient(law: BitLaw, x: &[f32], loss: &[f64]) -> Vec<f64> {
    let bits = x.len();
    assert_eq!(loss.len(), 1 << bits, "one loss per message");
    let q: Vec<f64> = x.iter().map(|&v| law.prob(f64::from(v))).collect();
    (0..bits)
        .map(|j| {
            // Bit j of the message index: the most significant bit is bit 0.
            let mask = 1usize << (bits - 1 - j);
            let mut diff = 0.0;
            for (m, &l) in loss.iter().enumerate() {
                if m & mask == 0 {
                    continue;
                }
                // p(other bits) with bit j set, minus the same message with it clear.
                let mut w = 1.0;
                for (k, &qk) in q.iter().enumerate() {
                    if k != j {
                        w *= if m & (1 << (bits - 1 - k)) != 0 { qk } else { 1.0 - qk };
                    }
                }
                diff += w * (l - loss[m ^ mask]);
            }
            law.dprob(f64::from(x[j])) * diff
        })
        .collect()
}

/// Every `bits`-bit message, one row each, by index (most significant bit first).
pub fn every_message(bits: usize) -> Array2<f32> {
    Array2::from_shape_fn((1 << bits, bits), |(v, b)| ((v >> (bits - 1 - b)) & 1) as f32)
}

/// One sender's exact dJ/dx when its message reaches `copies` receivers
/// through `channel`: `loss_at` gets the received copies to score (every
/// message once per copy, copy-major: `copies x 2^bits` rows) and returns
/// each row's loss ([`exact_from_losses`]).
pub fn exact_sender_gradient(
    law: BitLaw,
    channel: &Channel,
    x: &[f32],
    copies: usize,
    loss_at: impl FnOnce(ArrayView2<f32>) -> Vec<f64>,
) -> Option<Vec<f64>> {
    let every = every_message(x.len());
    let heard = ndarray::concatenate(ndarray::Axis(0), &vec![every.view(); copies]).expect("equal widths");
    exact_from_losses(law, channel, x, &loss_at(heard.view()))
}

/// One sender's exact dJ/dx from the loss of every received message at
/// each of its copies (`losses`: copy-major, 2^bits per copy, by message
/// index): each copy's corruption averaged exactly, the copies' losses
/// summed. `None` when the channel is cut.
pub fn exact_from_losses(law: BitLaw, channel: &Channel, x: &[f32], losses: &[f64]) -> Option<Vec<f64>> {
    let m = 1usize << x.len();
    assert_eq!(losses.len() % m, 0, "one loss per message and copy");
    let mut total = vec![0.0f64; m];
    for copy in losses.chunks_exact(m) {
        let sent = channel.expected_over_outcomes(x.len(), copy)?;
        total.iter_mut().zip(&sent).for_each(|(t, l)| *t += l);
    }
    Some(exact_gradient(law, x, &total))
}

/// What the receivers make of the copies they heard, for a gradient
/// estimate: dL/d(received) (a pathwise unit's) and the loss at each copy
/// (the score-function unit's), one row each.
#[derive(Debug, Clone)]
pub struct Heard {
    /// dL/d(received), rows as the copies.
    pub d: Array2<f32>,
    /// The loss at each copy.
    pub loss: Vec<f64>,
}

/// `draws` estimates of each sender's dJ/dx as training makes them: the
/// unit's training forward of each row of `x` (senders x bits; fresh noise
/// per draw), each message sent to `copies` receivers through a channel
/// draw per copy, `heard` mapping the received copies to the receivers'
/// [`Heard`]. A pathwise unit goes back through the channel and the unit; the
/// score-function unit weights its score by the summed loss of the sender's
/// copies less `baseline` (the entropy bonus, a known term of the update
/// rather than of the estimate, is left out). Rows, of the result and of
/// what `heard` gets within each copy's block: sender-major, then draw; the
/// copies' blocks follow one another.
pub fn estimated_gradients(
    unit: &DiscretizationUnit,
    channel: &Channel,
    x: ArrayView2<f32>,
    (draws, copies): (usize, usize),
    (rng, baseline): (&mut Rng, f64),
    heard: impl FnOnce(ArrayView2<f32>) -> Heard,
) -> Array2<f32> {
    let (senders, bits) = x.dim();
    let rows = senders * draws;
    let logits = Array2::from_shape_fn((rows, bits), |(r, b)| x[[r / draws, b]]);
    let (m, unit_cache) = unit.forward_train(logits.view(), rng);
    let sent = ndarray::concatenate(ndarray::Axis(0), &vec![m.view(); copies]).expect("equal widths");
    let (received, channel_cache) = channel.forward(sent.view(), bits, rng);
    let h = heard(received.view());
    if unit.discretizer().estimator() == Estimator::ScoreFunction {
        assert_eq!(h.loss.len(), rows * copies, "one loss per heard copy");
        let mut g = unit_cache.dm_dx;
        for (r, mut row) in g.rows_mut().into_iter().enumerate() {
            let loss: f64 = (0..copies).map(|c| h.loss[c * rows + r]).sum();
            row *= (loss - baseline) as f32;
        }
        return g;
    }
    let d_sent = channel.backward(&channel_cache, h.d.view());
    let mut d_m = Array2::zeros((rows, bits));
    for c in 0..copies {
        d_m += &d_sent.slice(ndarray::s![c * rows..(c + 1) * rows, ..]);
    }
    unit.backward(&unit_cache, d_m.view())
}

/// The clip of a bias or variance ratio drawn as log10 (the mechanism PNG,
/// the recording's mechanism views): where the exact gradient vanishes (a
/// unit saturated far past its noise) a ratio to it reaches 10^70, and one
/// such seed would flatten every other curve or rule a mean over seeds.
pub const LOG_RATIO_CLIP: f64 = 6.0;

/// A bias or variance ratio as it is drawn: log10, clipped to
/// +-[`LOG_RATIO_CLIP`] (+inf reads as the upper clip); NaN where the ratio is
/// not positive (not measured, or STE's zero variance), so it is not drawn.
pub fn log10_ratio(ratio: f64) -> f64 {
    if ratio > 0.0 {
        ratio.log10().clamp(-LOG_RATIO_CLIP, LOG_RATIO_CLIP)
    } else {
        f64::NAN
    }
}

/// How one unit's estimate relates to the exact gradient (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradientDiagnostics {
    /// Cosine similarity of the mean estimate with the exact gradient.
    pub cosine: f64,
    /// ||E ĝ - g|| / ||g||, the sampling part of the error removed.
    pub bias: f64,
    /// tr Cov(ĝ) / ||g||^2.
    pub variance: f64,
    /// ||g|| per sender (root mean square over the probe's senders).
    pub norm: f64,
}

impl GradientDiagnostics {
    /// All NaN: no diagnostics (a baseline, a task without them, or switched off).
    pub const NONE: Self = Self {
        cosine: f64::NAN,
        bias: f64::NAN,
        variance: f64::NAN,
        norm: f64::NAN,
    };
}

/// The diagnostics of `draws` (one estimate per row, K >= 2 rows) against
/// `exact` (same width: the probe's senders' gradients side by side);
/// `senders` scales the norm to one sender's. NaN where g = 0.
pub fn summarize(exact: &[f64], draws: &Array2<f64>, senders: usize) -> GradientDiagnostics {
    let (k, d) = draws.dim();
    assert_eq!(d, exact.len(), "one estimate per draw, as wide as the exact gradient");
    assert!(k >= 2, "a variance needs two draws");
    let mean = draws.mean_axis(ndarray::Axis(0)).expect("k >= 2 rows");
    let g2: f64 = exact.iter().map(|g| g * g).sum();
    let trace: f64 = draws
        .rows()
        .into_iter()
        .map(|r| r.iter().zip(&mean).map(|(a, m)| (a - m).powi(2)).sum::<f64>())
        .sum::<f64>()
        / (k - 1) as f64;
    let err2: f64 = mean.iter().zip(exact).map(|(m, g)| (m - g).powi(2)).sum();
    let dot: f64 = mean.iter().zip(exact).map(|(m, g)| m * g).sum();
    let m2: f64 = mean.iter().map(|m| m * m).sum();
    let norm = (g2 / senders.max(1) as f64).sqrt();
    if g2 <= 0.0 || !g2.is_finite() {
        return GradientDiagnostics {
            norm,
            ..GradientDiagnostics::NONE
        };
    }
    GradientDiagnostics {
        cosine: if m2 > 0.0 { dot / (m2 * g2).sqrt() } else { 0.0 },
        bias: ((err2 - trace / k as f64).max(0.0) / g2).sqrt(),
        variance: trace / g2,
        norm,
    }
}

/// Checks `exact` against the score function's unbiased estimate of dJ/dx,
/// the mean of L(m) d log p(m | x) / dx over `hard` messages drawn from the
/// law at `x` (one row each, `loss[d]` the loss of row d): every coordinate
/// within 5 standard errors. For the trainers' tests.
#[cfg(test)]
pub(crate) fn assert_score_function_agrees(
    law: BitLaw,
    x: &[f32],
    hard: ArrayView2<f32>,
    loss: &[f64],
    exact: &[f64],
    what: &str,
) {
    let draws = hard.nrows();
    for (b, (&xb, &g)) in x.iter().zip(exact).enumerate() {
        let (xb, q1) = (f64::from(xb), law.prob(f64::from(xb)));
        let scores: Vec<f64> = (0..draws)
            .map(|d| loss[d] * (f64::from(hard[[d, b]]) - q1) / (q1 * (1.0 - q1)) * law.dprob(xb))
            .collect();
        let mean = scores.iter().sum::<f64>() / draws as f64;
        let var = scores.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (draws - 1) as f64;
        let se = (var / draws as f64).sqrt();
        assert!(
            (mean - g).abs() < 5.0 * se + 1e-9,
            "{what} bit {b}: exact {g} vs score function {mean} ± {se}"
        );
    }
}

#[cfg(test)]
mod tests {
    /// Ratios read as their log10 inside the clip, the clip beyond it, and
    /// are not drawn where they are not positive.
    #[test]
    fn ratios_are_drawn_as_clipped_log10() {
        use super::log10_ratio;
        assert_eq!(log10_ratio(1000.0), 3.0);
        assert_eq!(log10_ratio(1e-3), -3.0);
        assert_eq!(log10_ratio(1e70), 6.0);
        assert_eq!(log10_ratio(f64::INFINITY), 6.0);
        assert_eq!(log10_ratio(1e-300), -6.0);
        for v in [0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
            assert!(log10_ratio(v).is_nan(), "{v}");
        }
    }

    use super::*;
    use crate::communication::units::{phi_cdf, DiscretizationUnit, UnitKind, UnitParams};
    use crate::rng::rng_from_seed;

    /// E_n[f(x + n)] for n ~ N(0, sigma^2), by the midpoint rule on +-10 sigma.
    fn gauss_mean(f: impl Fn(f64) -> f64, x: f64, sigma: f64) -> f64 {
        let steps = 200_000;
        let h = 20.0 * sigma / steps as f64;
        (0..steps)
            .map(|i| {
                let n = -10.0 * sigma + (i as f64 + 0.5) * h;
                f(x + n) * (-(n * n) / (2.0 * sigma * sigma)).exp()
            })
            .sum::<f64>()
            * h
            / (sigma * (2.0 * std::f64::consts::PI).sqrt())
    }

    /// K draws of a unit's one-bit estimate for L(m) = a m + c: dL/dm = a,
    /// so the estimate is a dm/dx at the draw.
    fn one_bit_draws(unit: UnitKind, x: f32, a: f64, k: usize, seed: u64) -> Array2<f64> {
        let u: DiscretizationUnit = unit.build(UnitParams::default()).unwrap();
        let xs = Array2::from_elem((k, 1), x);
        let (_, cache) = u.forward_train(xs.view(), &mut rng_from_seed(seed));
        cache.dm_dx.mapv(|d| a * f64::from(d))
    }

    /// One bit, a linear receiver loss L(m) = a m + c: J(x) = c + a P(1 | x),
    /// so dJ/dx = a p'(x) in closed form, for both laws.
    #[test]
    fn one_bit_linear_loss_has_the_closed_form_gradient() {
        let (a, c) = (-1.7, 0.4);
        for x in [-3.0f32, -0.5, 0.0, 0.8, 2.5] {
            let probit = exact_gradient(BitLaw::Probit { sigma: 2.0 }, &[x], &[c, a + c])[0];
            let want = a * (-(f64::from(x) / 2.0).powi(2) / 2.0).exp() / (2.0 * (2.0 * std::f64::consts::PI).sqrt());
            assert!((probit - want).abs() < 1e-9, "probit at {x}: {probit} vs {want}");
            let logistic = exact_gradient(BitLaw::Logistic, &[x], &[c, a + c])[0];
            let s = 1.0 / (1.0 + (-f64::from(x)).exp());
            assert!((logistic - a * s * (1.0 - s)).abs() < 1e-9, "logistic at {x}");
        }
    }

    /// STE's estimate is the constant a: no variance, cosine 1 (same sign),
    /// bias |1 / p'(x) - 1| exactly.
    #[test]
    fn ste_on_one_bit_has_its_closed_form_bias_and_no_variance() {
        let (a, x) = (2.0, 0.7f32);
        let law = BitLaw::Probit { sigma: 2.0 };
        let g = exact_gradient(law, &[x], &[0.0, a]);
        let d = summarize(&g, &one_bit_draws(UnitKind::Ste, x, a, 64, 1), 1);
        let dp = law.dprob(f64::from(x));
        assert_eq!(d.variance, 0.0);
        assert!((d.cosine - 1.0).abs() < 1e-12);
        assert!(
            (d.bias - (1.0 / dp - 1.0).abs()).abs() < 1e-9,
            "{} vs {}",
            d.bias,
            1.0 / dp - 1.0
        );
        assert!((d.norm - (a * dp).abs()).abs() < 1e-12);
    }

    /// The DRU's estimate a sigmoid'(x + n) has mean a E[sigmoid'(x + n)]
    /// (quadrature) and a variance of its own (quadrature): the diagnostics
    /// of many draws read both, within a few standard errors.
    #[test]
    fn dru_on_one_bit_reads_the_bias_and_variance_of_its_estimator() {
        let (a, x, sigma, k) = (1.0, 0.5f32, 2.0, 40_000);
        let ds = |z: f64| {
            let s = 1.0 / (1.0 + (-z).exp());
            s * (1.0 - s)
        };
        let mean = a * gauss_mean(ds, f64::from(x), sigma);
        let second = a * a * gauss_mean(|z| ds(z).powi(2), f64::from(x), sigma);
        let var = second - mean * mean;
        let law = BitLaw::Probit { sigma };
        let g = exact_gradient(law, &[x], &[0.0, a])[0];
        let d = summarize(&[g], &one_bit_draws(UnitKind::Dru, x, a, k, 7), 1);
        let want_bias = (mean - g).abs() / g.abs();
        let se_mean = (var / k as f64).sqrt() / g.abs();
        assert!(
            (d.bias - want_bias).abs() < 4.0 * se_mean,
            "bias {} vs {want_bias} (se {se_mean})",
            d.bias
        );
        // The sample variance's standard error: sqrt((m4 - var^2) / k), m4 <= range^4 / 16 is loose; use the fourth moment.
        let m4 = gauss_mean(|z| (a * ds(z) - mean).powi(4), f64::from(x), sigma);
        let se_var = ((m4 - var * var) / k as f64).sqrt() / (g * g);
        assert!(
            (d.variance - var / (g * g)).abs() < 4.0 * se_var,
            "variance {} vs {}",
            d.variance,
            var / (g * g)
        );
        assert!(d.cosine > 0.999, "one coordinate of one sign: {}", d.cosine);
    }

    /// Two bits and a loss that is not additive: the exact gradient is the
    /// derivative of J computed by hand from the four messages' probabilities.
    #[test]
    fn two_bit_gradient_equals_the_derivative_of_the_enumerated_objective() {
        let loss = [0.3, -1.0, 2.0, 0.5];
        let x = [0.4f32, -1.1];
        for law in [BitLaw::Probit { sigma: 2.0 }, BitLaw::Logistic] {
            let j = |x: [f64; 2]| {
                let (q0, q1) = (law.prob(x[0]), law.prob(x[1]));
                (1.0 - q0) * (1.0 - q1) * loss[0]
                    + (1.0 - q0) * q1 * loss[1]
                    + q0 * (1.0 - q1) * loss[2]
                    + q0 * q1 * loss[3]
            };
            let g = exact_gradient(law, &x, &loss);
            for b in 0..2 {
                let h = 1e-5;
                let mut up = [f64::from(x[0]), f64::from(x[1])];
                let mut down = up;
                up[b] += h;
                down[b] -= h;
                let fd = (j(up) - j(down)) / (2.0 * h);
                assert!((fd - g[b]).abs() < 1e-7, "{law:?} bit {b}: {} vs {fd}", g[b]);
            }
        }
    }

    #[test]
    fn the_normal_cdf_has_its_tabulated_values() {
        for (z, want) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_542_9),
            (-2.0, 0.022_750_131_948_179_195),
            (3.5, 0.999_767_370_920_964_2),
            (-6.0, 9.865_876_450_377e-10),
        ] {
            let got = phi_cdf(z);
            assert!((got - want).abs() < 1e-14 + 1e-9 * want, "Phi({z}) = {got}, not {want}");
        }
    }

    #[test]
    fn a_zero_gradient_gives_nan_ratios_and_baselines_have_no_law() {
        let d = summarize(&[0.0, 0.0], &Array2::from_elem((3, 2), 1.0), 1);
        assert!(d.cosine.is_nan() && d.bias.is_nan() && d.variance.is_nan());
        assert_eq!(d.norm, 0.0);
        assert!(BitLaw::of(UnitKind::NoComm, UnitParams::default()).is_none());
        assert!(BitLaw::of(UnitKind::Continuous, UnitParams::default()).is_none());
        assert_eq!(
            BitLaw::of(UnitKind::Ste, UnitParams::default()),
            Some(BitLaw::Probit { sigma: 2.0 })
        );
    }
}
