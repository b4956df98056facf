//! The five discretization units of the paper (Table 2), one value per message bit.
//!
//! Each unit has three faces:
//! - a **training forward** `m = f(x, noise)`, drawn with fresh noise;
//! - a **surrogate backward** `dm/dx`, evaluated at the *same* noise draw as the
//!   forward (a straight-through unit's backward is the derivative of its soft
//!   function at that draw);
//! - an **evaluation forward** that gives exactly 0 or 1.
//!
//! | unit | training forward | backward (surrogate) | evaluation |
//! |---|---|---|---|
//! | STE | H(x) | identity | H(x) |
//! | DRU | sigmoid(x + n) | d/dx sigmoid(x + n) | H(x) |
//! | GS | softmax((log s + g1)/tau, (log(1-s) + g2)/tau)\[0\] | same function | one_hot(argmax(g + log pi))\[0\] |
//! | ST-DRU | H(x + n) | d/dx sigmoid(x + n) | H(x) |
//! | ST-GS | one_hot(argmax(g + log pi))\[0\] | GS softmax, same draws | one_hot(argmax(g + log pi))\[0\] |
//!
//! with n ~ N(0, sigma^2), g_i ~ Gumbel(0, 1), s = sigmoid(x). For two classes the
//! GS softmax is exactly `sigmoid((x + g1 - g2) / tau)`, since
//! `log s - log(1 - s) = x`; that is how it is computed (stable for any x).
//!
//! Two baselines go through the same trainer, as the floor and the ceiling every
//! unit sits between ([`UnitKind::BASELINES`]):
//! - **no communication** (`no-comm`): the channel is cut ([`UnitKind::channel`]
//!   turns any channel into [`Channel::Cut`]): receivers get zeros and senders no
//!   gradient; the sender still "speaks" H(x), so its protocol can be measured;
//! - **continuous** (`continuous`): m = sigmoid(x) in training and evaluation, no
//!   noise, no discretization: real-valued messages.
//!
//! A new unit is one [`Discretizer`] implementation (its arithmetic and the
//! law of its hard bit, [`Discretizer::hard_law`]) and one row of [`UNITS`]
//! with its [`UnitKind`] variant: every figure, table and benchmark iterates
//! over [`UnitKind::ALL`], read off the table, and nothing in either crate
//! matches on every unit (`crates/disco-core/tests/sixth_unit.rs` adds one
//! this way and runs the core's tests on it).

use ndarray::{Array2, ArrayView2, Zip};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::communication::channel::Channel;
use crate::error::{DiscoError, Result};
use crate::networks::recurrent::sigmoid_f32;
use crate::networks::{dispatch_simd, SimdKernel};
use crate::rng::Rng;

/// The logistic sigmoid, `1 / (1 + e^-x)` through [`crate::networks::recurrent::exp_f32`] (relative error
/// below 3e-7; exactly 0 < s <= 1 for every finite x), so that loops of it
/// vectorise and give the same bits in every build.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    sigmoid_f32(x)
}

/// ln x for a positive normal f32 without a library call (so loops of it
/// vectorise): x = 2^e m with m in [sqrt(1/2), sqrt(2)), ln(m) by Cephes'
/// logf polynomial of degree 9 in m - 1 (relative error about 1e-7), plus e
/// ln 2 in two parts. Plain IEEE operations in a fixed order: the same bits in
/// every build.
#[inline(always)]
#[allow(clippy::excessive_precision)] // Cephes' coefficients as published
pub fn ln_f32(x: f32) -> f32 {
    const SQRT_HALF: f32 = std::f32::consts::FRAC_1_SQRT_2;
    let bits = x.to_bits();
    let mut e = ((bits >> 23) & 0xff) as i32 - 126;
    // The mantissa as a float in [0.5, 1).
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
    let f = if m < SQRT_HALF {
        e -= 1;
        m + m - 1.0
    } else {
        m - 1.0
    };
    let e = e as f32;
    let z = f * f;
    let poly = ((((((((7.037_683_6e-2 * f - 1.151_461_0e-1) * f + 1.167_699_9e-1) * f - 1.242_014_1e-1) * f
        + 1.424_932_3e-1)
        * f
        - 1.666_805_8e-1)
        * f
        + 2.000_071_4e-1)
        * f
        - 2.499_999_4e-1)
        * f
        + 3.333_333_1e-1)
        * f
        * z;
    let y = poly + -2.121_944_4e-4 * e + -0.5 * z;
    (f + y) + 0.693_359_4 * e
}

/// A uniform draw on the open interval (0, 1) from 23 random bits: (k + 1/2) / 2^23,
/// so u and 1 - u are both exact and never 0.
#[inline(always)]
pub fn uniform_open(rng: &mut Rng) -> f32 {
    let k = rng.random::<u32>() >> 9;
    (k as f32 + 0.5) * (1.0 / 8_388_608.0)
}

/// Logistic(0, 1) from a uniform u in (0, 1): ln(u) - ln(1 - u), the difference
/// of two independent Gumbel(0, 1) draws (|value| < 16.7 from [`uniform_open`]).
#[inline(always)]
pub fn logistic_from_uniform(u: f32) -> f32 {
    ln_f32(u) - ln_f32(1.0 - u)
}

/// The Heaviside step, with H(0) = 0 (a bit is 1 only for a strictly positive input).
#[inline(always)]
pub fn heaviside(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// One standard Gumbel(0, 1) draw: -ln(-ln(u)), u uniform on the open interval (0, 1).
#[inline]
pub fn gumbel(rng: &mut Rng) -> f32 {
    // u in (0, 1): never exactly 0 (ln 0) nor 1 (ln ln 1 = ln 0).
    let u: f64 = rng.random::<f64>();
    let u = u.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON);
    (-(-u.ln()).ln()) as f32
}

/// The standard normal density.
pub fn phi_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// The standard normal CDF, by Marsaglia's series Phi(z) = 1/2 + phi(z) (z +
/// z^3/3 + z^5/(3 5) + ...), whose terms are all of one sign (no
/// cancellation: about 1e-15 absolute); 0 and 1 beyond |z| = 9.
pub fn phi_cdf(z: f64) -> f64 {
    if z <= -9.0 {
        return 0.0;
    }
    if z >= 9.0 {
        return 1.0;
    }
    let (mut term, mut sum, mut k) = (z, z, 1.0);
    while term.abs() > 1e-17 * sum.abs().max(1e-300) {
        k += 2.0;
        term *= z * z / k;
        sum += term;
    }
    (0.5 + phi_pdf(z) * sum).clamp(0.0, 1.0)
}

/// The parameters every unit may use. Defaults: sigma = 2 (DIAL's value), tau = 1
/// (the paper's Figure 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UnitParams {
    /// Standard deviation of the DRU's and ST-DRU's Gaussian noise.
    pub sigma: f32,
    /// Temperature of the Gumbel-Softmax (GS, ST-GS).
    pub tau: f32,
    /// The score-function unit samples its message in evaluation too (by
    /// default it sends the most likely one).
    pub sample_eval: bool,
}

impl Default for UnitParams {
    fn default() -> Self {
        Self {
            sigma: 2.0,
            tau: 1.0,
            sample_eval: false,
        }
    }
}

impl UnitParams {
    /// Turns an out-of-range value into a clear error.
    pub fn check(&self) -> Result<()> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(DiscoError::invalid(
                "sigma",
                self.sigma,
                "the DRU noise's standard deviation must be a finite number > 0",
            ));
        }
        if !(self.tau.is_finite() && self.tau > 0.0) {
            return Err(DiscoError::invalid(
                "tau",
                self.tau,
                "the Gumbel-Softmax temperature must be a finite number > 0",
            ));
        }
        Ok(())
    }
}

/// One discretization unit, element by element. The batch operations of
/// [`DiscretizationUnit`] are built on these.
pub trait Discretizer: Send + Sync + std::fmt::Debug {
    /// Draws the noise one element needs in training mode (0 for a unit without noise).
    /// For the Gumbel units it is `g1 - g2`, the only combination the output depends on.
    fn draw_noise(&self, rng: &mut Rng) -> f32;
    /// Training forward at a given noise draw: the output and the surrogate
    /// derivative dm/dx used by the backward pass, both at that draw.
    fn train(&self, x: f32, noise: f32) -> (f32, f32);
    /// The function whose derivative the backward uses, at a given noise draw
    /// (for finite-difference checks). For DRU and GS it is the forward itself.
    fn soft(&self, x: f32, noise: f32) -> f32;
    /// Evaluation forward: exactly 0 or 1 for the paper's units (GS and ST-GS
    /// still sample here); the continuous baseline stays real-valued.
    fn eval(&self, x: f32, rng: &mut Rng) -> f32;
    /// The law of the hard bit this unit's estimate is a gradient of, the
    /// objective the exact-gradient diagnostics judge it against (`None`
    /// when its messages are not bits: the continuous baseline).
    fn hard_law(&self, params: UnitParams) -> Option<BitLaw>;
    /// How the sender's gradient is estimated: through the message (the
    /// default) or by the score function, the derivative slot of
    /// [`Discretizer::train`] then holding d/dx log p(m | x).
    fn estimator(&self) -> Estimator {
        Estimator::Pathwise
    }
    /// The random part of one noise draw, taken from the generator in order;
    /// [`Discretizer::shape_noise`] of it is [`Discretizer::draw_noise`]. The
    /// default is the whole draw. Splitting the two lets a batch take its raw
    /// draws in one sequential pass and shape them in a vectorised one.
    fn draw_raw(&self, rng: &mut Rng) -> f32 {
        self.draw_noise(rng)
    }
    /// The noise a raw draw gives (the default: the draw itself).
    #[inline(always)]
    fn shape_noise(&self, raw: f32) -> f32 {
        raw
    }
    /// Training forward of a batch (row-major), one noise draw per element in
    /// order: the noise, the outputs and the surrogate derivatives. Built on
    /// the methods above (called statically inside, one dynamic call per
    /// batch: a default method is compiled for each unit): the raw draws first, one by one, then shaping and the forward
    /// element-wise in a loop the compiler vectorises. The values are those
    /// of [`Discretizer::draw_noise`] and [`Discretizer::train`] element by
    /// element (tested for every unit).
    fn train_batch(&self, x: &[f32], rng: &mut Rng, noise: &mut [f32], out: &mut [f32], deriv: &mut [f32]) {
        for n in noise.iter_mut() {
            *n = self.draw_raw(rng);
        }
        dispatch_simd(ShapeAndTrain {
            unit: self,
            x,
            noise,
            out,
            deriv,
        });
    }
}

/// The vectorised pass of [`Discretizer::train_batch`], a kernel that
/// [`dispatch_simd`] compiles into each SIMD build.
struct ShapeAndTrain<'a, D: ?Sized> {
    unit: &'a D,
    x: &'a [f32],
    noise: &'a mut [f32],
    out: &'a mut [f32],
    deriv: &'a mut [f32],
}

impl<D: Discretizer + ?Sized> SimdKernel for ShapeAndTrain<'_, D> {
    #[inline(always)]
    fn run(self) {
        let unit = self.unit;
        for (((&x, n), o), d) in self
            .x
            .iter()
            .zip(self.noise.iter_mut())
            .zip(self.out.iter_mut())
            .zip(self.deriv.iter_mut())
        {
            *n = unit.shape_noise(*n);
            (*o, *d) = unit.train(x, *n);
        }
    }
}

/// The law of one hard message bit given its logit, which defines J.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BitLaw {
    /// P(bit = 1) = Phi(x / sigma): a threshold of x + N(0, sigma^2) noise.
    Probit {
        /// The noise's standard deviation.
        sigma: f64,
    },
    /// P(bit = 1) = sigmoid(x): the Gumbel max of two classes with logits x and 0.
    Logistic,
}

impl BitLaw {
    /// The law a unit's estimate is judged against ([`Discretizer::hard_law`]):
    /// `None` for a unit whose channel is cut and for the continuous baseline.
    pub fn of(unit: UnitKind, params: UnitParams) -> Option<Self> {
        let facts = unit.facts();
        if facts.cuts_channel {
            return None;
        }
        (facts.build)(params).hard_law(params)
    }

    /// P(bit = 1 | x).
    pub fn prob(self, x: f64) -> f64 {
        match self {
            BitLaw::Probit { sigma } => phi_cdf(x / sigma),
            BitLaw::Logistic => 1.0 / (1.0 + (-x).exp()),
        }
    }

    /// d P(bit = 1 | x) / dx.
    pub fn dprob(self, x: f64) -> f64 {
        match self {
            BitLaw::Probit { sigma } => phi_pdf(x / sigma) / sigma,
            BitLaw::Logistic => {
                let s = 1.0 / (1.0 + (-x).exp());
                s * (1.0 - s)
            }
        }
    }
}

/// The continuous baseline: sigmoid(x) in both modes, its derivative backward.
#[derive(Debug, Clone, Copy)]
pub struct Continuous;

impl Discretizer for Continuous {
    fn draw_noise(&self, _rng: &mut Rng) -> f32 {
        0.0
    }
    #[inline(always)]
    fn train(&self, x: f32, _noise: f32) -> (f32, f32) {
        let s = sigmoid(x);
        (s, s * (1.0 - s))
    }
    fn soft(&self, x: f32, _noise: f32) -> f32 {
        sigmoid(x)
    }
    fn eval(&self, x: f32, _rng: &mut Rng) -> f32 {
        sigmoid(x)
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        None
    }
}

/// Straight-through estimator: H(x) forward, identity backward.
#[derive(Debug, Clone, Copy)]
pub struct Ste;

impl Discretizer for Ste {
    fn draw_noise(&self, _rng: &mut Rng) -> f32 {
        0.0
    }
    #[inline(always)]
    fn train(&self, x: f32, _noise: f32) -> (f32, f32) {
        (heaviside(x), 1.0)
    }
    fn soft(&self, x: f32, _noise: f32) -> f32 {
        x
    }
    fn eval(&self, x: f32, _rng: &mut Rng) -> f32 {
        heaviside(x)
    }
    fn hard_law(&self, params: UnitParams) -> Option<BitLaw> {
        // Judged against the DRU's noisy threshold at the same sigma.
        Some(BitLaw::Probit {
            sigma: f64::from(params.sigma),
        })
    }
}

/// DIAL's discretize/regularize unit: sigmoid(x + n) in training, H(x) in evaluation.
#[derive(Debug, Clone, Copy)]
pub struct Dru {
    /// Noise standard deviation.
    pub sigma: f32,
}

impl Discretizer for Dru {
    fn draw_noise(&self, rng: &mut Rng) -> f32 {
        let n: f32 = StandardNormal.sample(rng);
        self.sigma * n
    }
    #[inline(always)]
    fn train(&self, x: f32, noise: f32) -> (f32, f32) {
        let s = sigmoid(x + noise);
        (s, s * (1.0 - s))
    }
    fn soft(&self, x: f32, noise: f32) -> f32 {
        sigmoid(x + noise)
    }
    fn eval(&self, x: f32, _rng: &mut Rng) -> f32 {
        heaviside(x)
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        Some(BitLaw::Probit {
            sigma: f64::from(self.sigma),
        })
    }
}

/// Straight-through DRU: H(x + n) forward, the DRU's sigmoid derivative backward.
#[derive(Debug, Clone, Copy)]
pub struct StDru {
    /// Noise standard deviation.
    pub sigma: f32,
}

impl Discretizer for StDru {
    fn draw_noise(&self, rng: &mut Rng) -> f32 {
        Dru { sigma: self.sigma }.draw_noise(rng)
    }
    #[inline(always)]
    fn train(&self, x: f32, noise: f32) -> (f32, f32) {
        let s = sigmoid(x + noise);
        (heaviside(x + noise), s * (1.0 - s))
    }
    fn soft(&self, x: f32, noise: f32) -> f32 {
        sigmoid(x + noise)
    }
    fn eval(&self, x: f32, _rng: &mut Rng) -> f32 {
        heaviside(x)
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        Some(BitLaw::Probit {
            sigma: f64::from(self.sigma),
        })
    }
}

/// Draws `g1 - g2` for two independent Gumbel(0, 1) variables. That difference is
/// exactly Logistic(0, 1), so it is drawn as one: ln(u) - ln(1 - u), u uniform on
/// (0, 1) (two logarithms instead of the four that two Gumbel draws take).
fn gumbel_difference(rng: &mut Rng) -> f32 {
    logistic_from_uniform(uniform_open(rng))
}

/// The Gumbel-max sample for one bit: 1 when class 0 (probability sigmoid(x)) wins.
fn gumbel_max(x: f32, g: f32) -> f32 {
    heaviside(x + g)
}

/// Gumbel-Softmax: the relaxed sample in training, a hard Gumbel-max sample in evaluation.
#[derive(Debug, Clone, Copy)]
pub struct Gs {
    /// Softmax temperature.
    pub tau: f32,
}

impl Discretizer for Gs {
    fn draw_noise(&self, rng: &mut Rng) -> f32 {
        gumbel_difference(rng)
    }
    fn draw_raw(&self, rng: &mut Rng) -> f32 {
        uniform_open(rng)
    }
    #[inline(always)]
    fn shape_noise(&self, u: f32) -> f32 {
        logistic_from_uniform(u)
    }
    #[inline(always)]
    fn train(&self, x: f32, noise: f32) -> (f32, f32) {
        let y = sigmoid((x + noise) / self.tau);
        (y, y * (1.0 - y) / self.tau)
    }
    fn soft(&self, x: f32, noise: f32) -> f32 {
        sigmoid((x + noise) / self.tau)
    }
    fn eval(&self, x: f32, rng: &mut Rng) -> f32 {
        gumbel_max(x, gumbel_difference(rng))
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        Some(BitLaw::Logistic)
    }
}

/// Straight-through Gumbel-Softmax: hard sample forward, relaxed derivative backward.
#[derive(Debug, Clone, Copy)]
pub struct StGs {
    /// Softmax temperature (of the backward's relaxation).
    pub tau: f32,
}

impl Discretizer for StGs {
    fn draw_noise(&self, rng: &mut Rng) -> f32 {
        Gs { tau: self.tau }.draw_noise(rng)
    }
    fn draw_raw(&self, rng: &mut Rng) -> f32 {
        Gs { tau: self.tau }.draw_raw(rng)
    }
    #[inline(always)]
    fn shape_noise(&self, u: f32) -> f32 {
        Gs { tau: self.tau }.shape_noise(u)
    }
    #[inline(always)]
    fn train(&self, x: f32, noise: f32) -> (f32, f32) {
        let y = sigmoid((x + noise) / self.tau);
        (gumbel_max(x, noise), y * (1.0 - y) / self.tau)
    }
    fn soft(&self, x: f32, noise: f32) -> f32 {
        sigmoid((x + noise) / self.tau)
    }
    fn eval(&self, x: f32, rng: &mut Rng) -> f32 {
        gumbel_max(x, gumbel_difference(rng))
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        Some(BitLaw::Logistic)
    }
}

/// How a unit's sender gradient is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// Through the message: dL/dx = dL/dm dm/dx, dm/dx the unit's
    /// (surrogate) derivative; the receivers' gradient crosses the channel.
    Pathwise,
    /// The score function (REINFORCE): dL/dx = (L(m) - b) d/dx log p(m | x),
    /// L the loss of the sender's receivers at the message it sent and b a
    /// baseline; no gradient crosses the channel, only the loss's value.
    ScoreFunction,
    /// None: the sender's network outputs Q-values of its 2^bits messages,
    /// chooses one epsilon-greedily and learns them by Q-learning on the team
    /// reward (RIAL); nothing crosses the channel, not even a loss.
    QLearning,
}

/// The score-function (REINFORCE) estimator of the hard bit's objective, as
/// a unit: in training m ~ Bernoulli(sigmoid(x)) (a logistic draw
/// thresholded, the Gumbel-max sample of ST-GS), and backward the score
/// d/dx log p(m | x) = m - sigmoid(x), which the trainer scales by the
/// receivers' loss less a baseline ([`Estimator::ScoreFunction`]).
/// Evaluation sends the most likely message, H(x), or a sample with
/// [`UnitParams::sample_eval`].
#[derive(Debug, Clone, Copy)]
pub struct Reinforce {
    /// Sample in evaluation too.
    pub sample_eval: bool,
}

/// The Gumbel-Softmax's noise, whose draws do not depend on its temperature.
const LOGISTIC_NOISE: Gs = Gs { tau: 1.0 };

impl Discretizer for Reinforce {
    fn draw_noise(&self, rng: &mut Rng) -> f32 {
        LOGISTIC_NOISE.draw_noise(rng)
    }
    fn draw_raw(&self, rng: &mut Rng) -> f32 {
        LOGISTIC_NOISE.draw_raw(rng)
    }
    #[inline(always)]
    fn shape_noise(&self, u: f32) -> f32 {
        LOGISTIC_NOISE.shape_noise(u)
    }
    #[inline(always)]
    fn train(&self, x: f32, noise: f32) -> (f32, f32) {
        let m = gumbel_max(x, noise);
        (m, m - sigmoid(x))
    }
    /// log p(m | x) at the sample the noise gives: m x - ln(1 + e^x).
    fn soft(&self, x: f32, noise: f32) -> f32 {
        gumbel_max(x, noise) * x - (x.max(0.0) + (-x.abs()).exp().ln_1p())
    }
    fn eval(&self, x: f32, rng: &mut Rng) -> f32 {
        if self.sample_eval {
            gumbel_max(x, gumbel_difference(rng))
        } else {
            heaviside(x)
        }
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        Some(BitLaw::Logistic)
    }
    fn estimator(&self) -> Estimator {
        Estimator::ScoreFunction
    }
}

/// RIAL's message, as a unit: the sender's network outputs Q-values of its
/// 2^bits messages, which [`crate::learning::dial::rial::bit_gaps`] turns into
/// one value per bit, the best message with that bit set less the best with it
/// clear; the greedy message is then H(gap) bit by bit, in training and in
/// evaluation alike (RIAL explores by epsilon, not by noise). Its derivative
/// is zero: no gradient crosses the channel ([`Estimator::QLearning`]).
#[derive(Debug, Clone, Copy)]
pub struct Rial;

impl Discretizer for Rial {
    fn draw_noise(&self, _rng: &mut Rng) -> f32 {
        0.0
    }
    #[inline(always)]
    fn train(&self, x: f32, _noise: f32) -> (f32, f32) {
        (heaviside(x), 0.0)
    }
    /// Constant: no differentiable path runs through a RIAL message (its
    /// derivative, 0, is the backward).
    fn soft(&self, _x: f32, _noise: f32) -> f32 {
        0.0
    }
    fn eval(&self, x: f32, _rng: &mut Rng) -> f32 {
        heaviside(x)
    }
    fn hard_law(&self, _params: UnitParams) -> Option<BitLaw> {
        None
    }
    fn estimator(&self) -> Estimator {
        Estimator::QLearning
    }
}

/// The units by name, as on every command line (`dru ste gs st-dru st-gs`, and the
/// baselines `no-comm continuous`). Everything said of a unit besides its
/// arithmetic is its row of [`UNITS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnitKind {
    /// Discretize/regularize unit (DIAL).
    Dru,
    /// Straight-through estimator.
    Ste,
    /// Gumbel-Softmax.
    Gs,
    /// Straight-through DRU (new in the paper).
    StDru,
    /// Straight-through Gumbel-Softmax.
    StGs,
    /// Baseline: no communication (the channel is cut; the sender sends H(x)).
    NoComm,
    /// Baseline: continuous messages sigmoid(x), no discretization.
    Continuous,
    /// The score-function (REINFORCE) estimator: sampled bits, no gradient
    /// through the channel.
    Reinforce,
    /// RIAL: messages chosen epsilon-greedily from message Q-values learned by
    /// Q-learning, no gradient through the channel.
    Rial,
}

/// One unit's facts: its names, its colour, whether it is a baseline and
/// what it does to the channel, and how it is built.
#[derive(Debug, Clone, Copy)]
pub struct UnitFacts {
    /// Which unit.
    pub kind: UnitKind,
    /// The command-line name (`st-dru`), also the tables' and the recordings'.
    pub name: &'static str,
    /// The paper's label (`ST-DRU`).
    pub label: &'static str,
    /// Its colour, the same in every recording and figure.
    pub color: [u8; 3],
    /// The colour's name, for legends written in words (the recordings' notebooks).
    pub color_name: &'static str,
    /// A baseline (the floor or the ceiling) rather than one of the paper's units.
    pub baseline: bool,
    /// It cuts the channel, whatever the experiment's ([`Channel::Cut`]).
    pub cuts_channel: bool,
    /// The trainer's flags only this unit (and others that name them) reads:
    /// giving one to a sweep none of whose units reads it is an error.
    pub reads: &'static [&'static str],
    /// Builds its arithmetic from checked parameters.
    pub build: fn(UnitParams) -> Box<dyn Discretizer>,
}

/// Every unit and baseline, in the paper's table order then the baselines':
/// the one table of unit facts. A new unit is one [`Discretizer`]
/// implementation and one row here (with its [`UnitKind`] variant); every
/// figure, table and benchmark iterates over [`UnitKind::ALL`], read off
/// this table.
pub const UNITS: &[UnitFacts] = &[
    UnitFacts {
        kind: UnitKind::Dru,
        name: "dru",
        label: "DRU",
        color: [31, 119, 180],
        color_name: "blue",
        baseline: false,
        cuts_channel: false,
        reads: &["sigma", "sigma-schedule", "sigma-end", "schedule-iterations"],
        build: |p| Box::new(Dru { sigma: p.sigma }),
    },
    UnitFacts {
        kind: UnitKind::Ste,
        name: "ste",
        label: "STE",
        color: [255, 127, 14],
        color_name: "orange",
        baseline: false,
        cuts_channel: false,
        reads: &[],
        build: |_| Box::new(Ste),
    },
    UnitFacts {
        kind: UnitKind::Gs,
        name: "gs",
        label: "GS",
        color: [44, 160, 44],
        color_name: "green",
        baseline: false,
        cuts_channel: false,
        reads: &["tau", "tau-schedule", "tau-end", "schedule-iterations"],
        build: |p| Box::new(Gs { tau: p.tau }),
    },
    UnitFacts {
        kind: UnitKind::StDru,
        name: "st-dru",
        label: "ST-DRU",
        color: [214, 39, 40],
        color_name: "red",
        baseline: false,
        cuts_channel: false,
        reads: &["sigma", "sigma-schedule", "sigma-end", "schedule-iterations"],
        build: |p| Box::new(StDru { sigma: p.sigma }),
    },
    UnitFacts {
        kind: UnitKind::StGs,
        name: "st-gs",
        label: "ST-GS",
        color: [148, 103, 189],
        color_name: "purple",
        baseline: false,
        cuts_channel: false,
        reads: &["tau", "tau-schedule", "tau-end", "schedule-iterations"],
        build: |p| Box::new(StGs { tau: p.tau }),
    },
    UnitFacts {
        kind: UnitKind::NoComm,
        name: "no-comm",
        label: "No comm.",
        color: [127, 127, 127],
        color_name: "grey",
        baseline: true,
        cuts_channel: true,
        reads: &[],
        build: |_| Box::new(Ste),
    },
    UnitFacts {
        kind: UnitKind::Continuous,
        name: "continuous",
        label: "Continuous",
        color: [23, 23, 23],
        color_name: "black",
        baseline: true,
        cuts_channel: false,
        reads: &[],
        build: |_| Box::new(Continuous),
    },
    UnitFacts {
        kind: UnitKind::Reinforce,
        name: "reinforce",
        label: "REINFORCE",
        color: [23, 190, 207],
        color_name: "cyan",
        baseline: false,
        cuts_channel: false,
        reads: &[
            "reinforce-baseline",
            "reinforce-baseline-rate",
            "entropy-coef",
            "reinforce-sample-eval",
        ],
        build: |p| {
            Box::new(Reinforce {
                sample_eval: p.sample_eval,
            })
        },
    },
    UnitFacts {
        kind: UnitKind::Rial,
        name: "rial",
        label: "RIAL",
        color: [140, 86, 75],
        color_name: "brown",
        baseline: false,
        cuts_channel: false,
        reads: &[],
        build: |_| Box::new(Rial),
    },
];

/// The first `N` units of [`UNITS`] whose `baseline` is `baseline`, in table order.
const fn units_where<const N: usize>(baseline: bool) -> [UnitKind; N] {
    let mut out = [UnitKind::Dru; N];
    let (mut i, mut n) = (0, 0);
    while i < UNITS.len() {
        if UNITS[i].baseline == baseline && n < N {
            out[n] = UNITS[i].kind;
            n += 1;
        }
        i += 1;
    }
    assert!(n == N, "the table has another number of such units");
    out
}

impl UnitKind {
    /// The paper's five units, in its table order.
    pub const PAPER: [UnitKind; 5] = units_where(false);

    /// The baselines: the floor (no communication) and the ceiling (continuous).
    pub const BASELINES: [UnitKind; 2] = units_where(true);

    /// Every unit and baseline: what sweeps run by default.
    pub const ALL: [UnitKind; UNITS.len()] = {
        let mut out = [UnitKind::Dru; UNITS.len()];
        let mut i = 0;
        while i < UNITS.len() {
            out[i] = UNITS[i].kind;
            i += 1;
        }
        out
    };

    /// Its row of [`UNITS`].
    pub fn facts(self) -> &'static UnitFacts {
        UNITS
            .iter()
            .find(|f| f.kind == self)
            .expect("every unit has its row (tested)")
    }

    /// Whether this is a baseline rather than one of the paper's units.
    pub fn is_baseline(self) -> bool {
        self.facts().baseline
    }

    /// The channel this unit's messages go through: the experiment's, except for
    /// the no-communication baseline, which cuts it.
    pub fn channel(self, experiment_channel: Channel) -> Channel {
        if self.facts().cuts_channel {
            Channel::Cut
        } else {
            experiment_channel
        }
    }

    /// The command-line name (`st-dru`).
    pub fn name(self) -> &'static str {
        self.facts().name
    }

    /// The paper's label (`ST-DRU`).
    pub fn label(self) -> &'static str {
        self.facts().label
    }

    /// Parses a command-line name; an unknown one is an error listing the known ones.
    pub fn from_name(name: &str) -> Result<Self> {
        UNITS.iter().find(|f| f.name == name).map(|f| f.kind).ok_or_else(|| {
            let known: Vec<&str> = UNITS.iter().map(|f| f.name).collect();
            DiscoError::invalid("unit", name, format!("expected one of {}", known.join(", ")))
        })
    }

    /// A colour per unit, the same in every recording and figure.
    pub fn color(self) -> [u8; 3] {
        self.facts().color
    }

    /// Its colour's name, for legends written in words (the recordings' notebooks).
    pub fn color_name(self) -> &'static str {
        self.facts().color_name
    }

    /// Builds the unit with checked parameters.
    pub fn build(self, params: UnitParams) -> Result<DiscretizationUnit> {
        params.check()?;
        Ok(DiscretizationUnit {
            kind: self,
            inner: (self.facts().build)(params),
        })
    }
}

impl std::str::FromStr for UnitKind {
    type Err = DiscoError;
    fn from_str(s: &str) -> Result<Self> {
        Self::from_name(s)
    }
}

impl std::fmt::Display for UnitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a unit's backward needs from its training forward: dm/dx per element, at
/// the noise that was drawn.
#[derive(Debug, Clone, Default)]
pub struct UnitCache {
    /// The surrogate derivative, same shape as the input (rows x bits).
    pub dm_dx: Array2<f32>,
    /// The noise drawn for each element (0 for the units without noise).
    pub noise: Array2<f32>,
}

/// Which of a unit's forwards a greedy play uses: evaluation mode (hard
/// messages; every evaluation return) or training mode (noise and relaxation
/// on, as training sends them; the train/eval gap's other return).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitMode {
    /// [`Discretizer::eval`].
    Eval,
    /// [`Discretizer::train`]'s output.
    Train,
}

/// A unit applied to whole batches (rows x bits).
#[derive(Debug)]
pub struct DiscretizationUnit {
    kind: UnitKind,
    inner: Box<dyn Discretizer>,
}

impl DiscretizationUnit {
    /// A unit of `kind` with another arithmetic (tests that plant a wrong one).
    #[cfg(test)]
    pub(crate) fn with_discretizer(kind: UnitKind, inner: Box<dyn Discretizer>) -> Self {
        Self { kind, inner }
    }

    /// Which unit this is.
    pub fn kind(&self) -> UnitKind {
        self.kind
    }

    /// The element-wise unit.
    pub fn discretizer(&self) -> &dyn Discretizer {
        self.inner.as_ref()
    }

    /// Training forward with fresh noise; returns the messages and the cache for backward.
    ///
    /// ST-DRU sends hard bits in training, H(x + n), and passes the gradient
    /// back through the derivative of sigmoid(x + n) at the same draw:
    ///
    /// ```
    /// use disco_core::communication::units::{UnitKind, UnitParams};
    /// use disco_core::rng::rng_from_seed;
    /// use ndarray::array;
    ///
    /// let unit = UnitKind::StDru.build(UnitParams { sigma: 2.0, tau: 1.0, ..UnitParams::default() })?;
    /// let x = array![[3.0_f32, -1.0, 0.5]];
    /// let (m, cache) = unit.forward_train(x.view(), &mut rng_from_seed(1));
    /// assert!(m.iter().all(|&b| b == 0.0 || b == 1.0));
    /// let dx = unit.backward(&cache, array![[1.0_f32, 1.0, 1.0]].view());
    /// assert!(dx.iter().all(|&g| g > 0.0 && g <= 0.25));
    /// // In evaluation every unit sends H(x).
    /// assert_eq!(unit.forward_eval(x.view(), &mut rng_from_seed(2)), array![[1.0_f32, 0.0, 1.0]]);
    /// # Ok::<(), disco_core::DiscoError>(())
    /// ```
    pub fn forward_train(&self, x: ArrayView2<f32>, rng: &mut Rng) -> (Array2<f32>, UnitCache) {
        let mut m = Array2::zeros((0, 0));
        let mut cache = UnitCache::default();
        self.forward_train_into(x, rng, &mut m, &mut cache);
        (m, cache)
    }

    /// [`DiscretizationUnit::forward_train`] into reused arrays (resized to
    /// `x`'s shape when they have another). Noise is drawn in row-major order:
    /// the same seed gives the same noise on any machine.
    pub fn forward_train_into(&self, x: ArrayView2<f32>, rng: &mut Rng, m: &mut Array2<f32>, cache: &mut UnitCache) {
        let (rows, cols) = x.dim();
        let x = x.as_standard_layout();
        let m = crate::networks::fit(m, rows, cols);
        let d = crate::networks::fit(&mut cache.dm_dx, rows, cols);
        let noise = crate::networks::fit(&mut cache.noise, rows, cols);
        self.inner.train_batch(
            x.as_slice().expect("standard layout"),
            rng,
            noise.as_slice_mut().expect("a fresh array is contiguous"),
            m.as_slice_mut().expect("a fresh array is contiguous"),
            d.as_slice_mut().expect("a fresh array is contiguous"),
        );
    }

    /// Training forward at given noise (same shape as `x`), for tests and analysis.
    pub fn forward_train_with_noise(&self, x: ArrayView2<f32>, noise: ArrayView2<f32>) -> (Array2<f32>, UnitCache) {
        let mut m = Array2::zeros(x.raw_dim());
        let mut d = Array2::zeros(x.raw_dim());
        Zip::from(&mut m)
            .and(&mut d)
            .and(&x)
            .and(&noise)
            .for_each(|m, d, &x, &n| {
                let (out, deriv) = self.inner.train(x, n);
                *m = out;
                *d = deriv;
            });
        (
            m,
            UnitCache {
                dm_dx: d,
                noise: noise.to_owned(),
            },
        )
    }

    /// Surrogate backward: dL/dx = dL/dm * dm/dx (element-wise).
    pub fn backward(&self, cache: &UnitCache, dm: ArrayView2<f32>) -> Array2<f32> {
        &dm * &cache.dm_dx
    }

    /// [`DiscretizationUnit::backward`] into a reused array.
    pub fn backward_into(&self, cache: &UnitCache, dm: ArrayView2<f32>, dx: &mut Array2<f32>) {
        let (rows, cols) = dm.dim();
        ndarray::Zip::from(crate::networks::fit(dx, rows, cols))
            .and(dm)
            .and(&cache.dm_dx)
            .for_each(|o, &g, &d| *o = g * d);
    }

    /// The forward of `mode`, messages only (playing, not training):
    /// [`DiscretizationUnit::forward_eval`] or the training forward's messages.
    pub fn forward_mode(&self, mode: UnitMode, x: ArrayView2<f32>, rng: &mut Rng) -> Array2<f32> {
        match mode {
            UnitMode::Eval => self.forward_eval(x, rng),
            UnitMode::Train => self.forward_train(x, rng).0,
        }
    }

    /// Evaluation forward: exactly 0 or 1 everywhere for the paper's units.
    pub fn forward_eval(&self, x: ArrayView2<f32>, rng: &mut Rng) -> Array2<f32> {
        let mut m = Array2::zeros(x.raw_dim());
        Zip::from(&mut m).and(&x).for_each(|m, &x| *m = self.inner.eval(x, rng));
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_from_seed;
    use ndarray::Array2;

    const DRAWS: usize = 20_000;

    fn params() -> UnitParams {
        UnitParams::default()
    }

    /// Standard normal CDF (Abramowitz-Stegun 7.1.26 through erf; |error| < 1.5e-7).
    fn phi(z: f64) -> f64 {
        let x = z / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
        let y = 1.0
            - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592)
                * t
                * (-x * x).exp();
        let erf = if x >= 0.0 { y } else { -y };
        0.5 * (1.0 + erf)
    }

    /// Five-sigma binomial tolerance on a proportion from `n` draws at probability p.
    fn binomial_tol(p: f64, n: usize) -> f64 {
        5.0 * (p * (1.0 - p) / n as f64).sqrt()
    }

    fn fraction_of_ones(unit: UnitKind, x: f32, train: bool, seed: u64) -> f64 {
        let u = unit.build(params()).unwrap();
        let mut rng = rng_from_seed(seed);
        let xs = Array2::from_elem((DRAWS, 1), x);
        let m = if train {
            u.forward_train(xs.view(), &mut rng).0
        } else {
            u.forward_eval(xs.view(), &mut rng)
        };
        m.iter().map(|&v| f64::from(v)).sum::<f64>() / DRAWS as f64
    }

    /// A batch's training forward (raw draws in one pass, shaping and the
    /// forward vectorised in another) gives, bit for bit, what drawing and
    /// training element by element gives, for every unit; and reused arrays
    /// of another shape are refitted.
    /// The table of facts is the one list of units: each row's name is the
    /// name serde gives its kind (saved files and flags agree), and no kind,
    /// name, label or colour appears twice.
    #[test]
    fn the_unit_table_has_one_row_per_unit() {
        use std::collections::HashSet;
        for f in UNITS {
            assert_eq!(serde_json::to_string(&f.kind).unwrap(), format!("\"{}\"", f.name));
            assert_eq!(f.kind.facts().name, f.name);
            assert_eq!(f.name.parse::<UnitKind>().unwrap(), f.kind);
            assert_eq!(f.kind.is_baseline(), UnitKind::BASELINES.contains(&f.kind));
        }
        let distinct = |v: Vec<String>| v.iter().collect::<HashSet<_>>().len() == UNITS.len();
        assert!(distinct(UNITS.iter().map(|f| format!("{:?}", f.kind)).collect()));
        assert!(distinct(UNITS.iter().map(|f| f.name.to_string()).collect()));
        assert!(distinct(UNITS.iter().map(|f| f.label.to_string()).collect()));
        assert!(distinct(UNITS.iter().map(|f| format!("{:?}", f.color)).collect()));
        let paper = [
            UnitKind::Dru,
            UnitKind::Ste,
            UnitKind::Gs,
            UnitKind::StDru,
            UnitKind::StGs,
        ];
        assert_eq!(UnitKind::PAPER, paper);
        assert_eq!(UnitKind::BASELINES, [UnitKind::NoComm, UnitKind::Continuous]);
        assert_eq!(UnitKind::ALL[..7], [&paper[..], &UnitKind::BASELINES[..]].concat()[..]);
        assert_eq!(UnitKind::NoComm.channel(Channel::Identity), Channel::Cut);
        assert_eq!(UnitKind::Ste.channel(Channel::Identity), Channel::Identity);
        let e = UnitKind::from_name("bogus").unwrap_err().to_string();
        assert!(e.contains("dru, ste, gs, st-dru, st-gs, no-comm, continuous"), "{e}");
    }

    #[test]
    fn batch_forward_equals_the_element_by_element_forward() {
        let x = Array2::from_shape_fn((37, 5), |(i, j)| (i as f32 - 18.0) * 0.37 + j as f32 * 0.11);
        for unit in UnitKind::ALL {
            let u = unit.build(params()).unwrap();
            let (mut m, mut cache) = (Array2::zeros((2, 2)), UnitCache::default());
            u.forward_train_into(x.view(), &mut rng_from_seed(9), &mut m, &mut cache);
            let mut rng = rng_from_seed(9);
            for ((&xv, &mv), (&dv, &nv)) in x.iter().zip(m.iter()).zip(cache.dm_dx.iter().zip(cache.noise.iter())) {
                let noise = u.discretizer().draw_noise(&mut rng);
                let (want_m, want_d) = u.discretizer().train(xv, noise);
                assert_eq!(
                    (nv.to_bits(), mv.to_bits(), dv.to_bits()),
                    (noise.to_bits(), want_m.to_bits(), want_d.to_bits()),
                    "{unit:?} at x = {xv}"
                );
            }
        }
    }

    /// ln_f32 against f64's ln over the normal range (relative error within
    /// 2 float epsilons, 0 at 1), and sigmoid within 3e-7 of f64's.
    #[test]
    fn vectorisable_log_and_sigmoid_are_accurate() {
        assert_eq!(ln_f32(1.0), 0.0);
        let mut worst = 0.0f64;
        let mut x = f32::MIN_POSITIVE;
        while x < 1e30 {
            for k in 0..50 {
                let v = x * (1.0 + k as f32 * 0.0213);
                let want = f64::from(v).ln();
                let err = (f64::from(ln_f32(v)) - want).abs() / want.abs().max(1.0);
                worst = worst.max(err);
            }
            x *= 3.7;
        }
        assert!(worst < 2.0 * f64::from(f32::EPSILON), "worst relative error {worst}");
        for i in -400..=400 {
            let x = i as f32 * 0.05;
            let want = 1.0 / (1.0 + (-f64::from(x)).exp());
            assert!(
                (f64::from(sigmoid(x)) - want).abs() < 3e-7 * want.max(1e-3),
                "sigmoid({x})"
            );
        }
        assert!(sigmoid(-200.0) > 0.0 && sigmoid(200.0) == 1.0);
    }

    /// uniform_open never gives 0 or 1 and has the uniform's mean and
    /// variance (5 sd on 20,000 draws); logistic_from_uniform of it has the
    /// Logistic(0, 1) variance pi^2 / 3 (5 sd: the fourth moment is 7 pi^4 / 15).
    #[test]
    fn open_uniform_and_logistic_noise_have_their_moments() {
        let mut rng = rng_from_seed(21);
        let u: Vec<f64> = (0..DRAWS).map(|_| f64::from(uniform_open(&mut rng))).collect();
        assert!(u.iter().all(|&v| v > 0.0 && v < 1.0));
        let n = DRAWS as f64;
        let mean = u.iter().sum::<f64>() / n;
        assert!((mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n).sqrt(), "mean {mean}");
        let l: Vec<f64> = u.iter().map(|&v| f64::from(logistic_from_uniform(v as f32))).collect();
        let var = l.iter().map(|v| v * v).sum::<f64>() / n;
        let pi2 = std::f64::consts::PI.powi(2);
        let sd = ((7.0 * pi2 * pi2 / 15.0 - pi2 * pi2 / 9.0) / n).sqrt();
        assert!((var - pi2 / 3.0).abs() < 5.0 * sd, "variance {var}");
    }

    #[test]
    fn evaluation_outputs_are_exactly_binary_and_deterministic_units_equal_heaviside() {
        let xs = Array2::from_shape_fn((50, 4), |(i, j)| (i as f32 - 25.0) * 0.3 + j as f32 * 0.01);
        for unit in UnitKind::PAPER {
            let u = unit.build(params()).unwrap();
            let mut rng = rng_from_seed(7);
            let m = u.forward_eval(xs.view(), &mut rng);
            assert!(
                m.iter().all(|&v| v == 0.0 || v == 1.0),
                "{unit}: non-binary eval output"
            );
            if matches!(unit, UnitKind::Ste | UnitKind::Dru | UnitKind::StDru) {
                for (&mi, &xi) in m.iter().zip(xs.iter()) {
                    assert_eq!(mi, heaviside(xi), "{unit}: eval output != H(x) at x = {xi}");
                }
            }
        }
    }

    #[test]
    fn straight_through_training_outputs_are_binary() {
        let xs = Array2::from_shape_fn((40, 3), |(i, _)| i as f32 * 0.1 - 2.0);
        for unit in [UnitKind::Ste, UnitKind::StDru, UnitKind::StGs] {
            let u = unit.build(params()).unwrap();
            let (m, _) = u.forward_train(xs.view(), &mut rng_from_seed(3));
            assert!(m.iter().all(|&v| v == 0.0 || v == 1.0), "{unit}");
        }
    }

    #[test]
    fn st_dru_training_gives_phi_of_x_over_sigma() {
        for (i, &x) in [-2.0f32, -0.1, 0.1, 2.0, 3.5].iter().enumerate() {
            let p = phi(f64::from(x) / 2.0);
            let got = fraction_of_ones(UnitKind::StDru, x, true, 100 + i as u64);
            assert!((got - p).abs() < binomial_tol(p, DRAWS), "x = {x}: {got} vs {p}");
        }
    }

    #[test]
    fn gumbel_units_give_sigmoid_of_x_in_training_and_evaluation() {
        for unit in [UnitKind::StGs, UnitKind::Gs] {
            for (i, &x) in [-2.0f32, -0.1, 0.1, 2.0].iter().enumerate() {
                let p = f64::from(sigmoid(x));
                // Training: ST-GS is a Bernoulli(sigmoid(x)) sample; GS's relaxed output
                // exceeds 1/2 exactly when that sample is 1.
                let u = unit.build(params()).unwrap();
                let xs = Array2::from_elem((DRAWS, 1), x);
                let (m, _) = u.forward_train(xs.view(), &mut rng_from_seed(200 + i as u64));
                let ones = m.iter().filter(|&&v| v > 0.5).count() as f64 / DRAWS as f64;
                assert!(
                    (ones - p).abs() < binomial_tol(p, DRAWS),
                    "{unit} train x = {x}: {ones} vs {p}"
                );
                let ev = fraction_of_ones(unit, x, false, 300 + i as u64);
                assert!(
                    (ev - p).abs() < binomial_tol(p, DRAWS),
                    "{unit} eval x = {x}: {ev} vs {p}"
                );
            }
        }
    }

    #[test]
    fn gumbel_difference_has_the_logistic_distribution_of_two_gumbels() {
        // P(g1 - g2 <= t) = sigmoid(t): compare the drawn difference, and the
        // difference of two Gumbel draws, with that CDF at a few points.
        let mut rng = rng_from_seed(21);
        let n = DRAWS;
        let a: Vec<f32> = (0..n).map(|_| gumbel_difference(&mut rng)).collect();
        let b: Vec<f32> = (0..n).map(|_| gumbel(&mut rng) - gumbel(&mut rng)).collect();
        for t in [-3.0f32, -1.0, 0.0, 0.5, 2.0] {
            let p = f64::from(sigmoid(t));
            for (name, v) in [("drawn", &a), ("two gumbels", &b)] {
                let f = v.iter().filter(|&&x| x <= t).count() as f64 / n as f64;
                assert!((f - p).abs() < binomial_tol(p, n), "{name} at {t}: {f} vs {p}");
            }
        }
    }

    #[test]
    fn gs_at_zero_with_unit_temperature_is_uniform() {
        // sigmoid(g1 - g2) with g1 - g2 ~ Logistic(0, 1) is Uniform(0, 1).
        let u = UnitKind::Gs.build(params()).unwrap();
        let xs = Array2::zeros((DRAWS, 1));
        let (m, _) = u.forward_train(xs.view(), &mut rng_from_seed(11));
        let mut v: Vec<f64> = m.iter().map(|&x| f64::from(x)).collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let n = v.len() as f64;
        let ks = v
            .iter()
            .enumerate()
            .map(|(i, &x)| ((i as f64 + 1.0) / n - x).abs().max((x - i as f64 / n).abs()))
            .fold(0.0, f64::max);
        // Kolmogorov-Smirnov critical value at alpha = 0.001: 1.95 / sqrt(n).
        assert!(ks < 1.95 / n.sqrt(), "KS distance {ks}");
    }

    #[test]
    fn dru_training_mean_matches_the_logit_normal_mean() {
        // E[sigmoid(x + n)] at x = 0 is 1/2 by symmetry; at x = 2, sigma = 2, the
        // output exceeds 1/2 with probability Phi(1).
        let u = UnitKind::Dru.build(params()).unwrap();
        let xs = Array2::from_elem((DRAWS, 1), 2.0f32);
        let (m, _) = u.forward_train(xs.view(), &mut rng_from_seed(5));
        let above = m.iter().filter(|&&v| v > 0.5).count() as f64 / DRAWS as f64;
        let p = phi(1.0);
        assert!((above - p).abs() < binomial_tol(p, DRAWS), "{above} vs {p}");
        assert!(m.iter().all(|&v| v > 0.0 && v < 1.0));
    }

    /// Central finite difference of the unit's soft function at fixed noise.
    fn fd_soft(d: &dyn Discretizer, x: f32, noise: f32) -> f64 {
        let h = 1e-3f64;
        let f = |x: f64| f64::from(d.soft(x as f32, noise));
        (f(f64::from(x) + h) - f(f64::from(x) - h)) / (2.0 * h)
    }

    #[test]
    fn backward_matches_finite_differences_at_the_drawn_noise() {
        let p = UnitParams {
            sigma: 2.0,
            tau: 0.7,
            ..UnitParams::default()
        };
        for unit in UnitKind::ALL {
            let u = unit.build(p).unwrap();
            let mut rng = rng_from_seed(9);
            let xs = Array2::from_shape_fn((30, 2), |(i, j)| (i as f32 - 15.0) * 0.2 + j as f32 * 0.05);
            let noise = Array2::from_shape_fn(xs.raw_dim(), |_| u.discretizer().draw_noise(&mut rng));
            let (m, cache) = u.forward_train_with_noise(xs.view(), noise.view());
            let dm = Array2::from_shape_fn(xs.raw_dim(), |(i, j)| 1.0 + 0.1 * (i + j) as f32);
            let dx = u.backward(&cache, dm.view());
            for ((&x, &n), ((&g, &up), &out)) in xs.iter().zip(noise.iter()).zip(dx.iter().zip(dm.iter()).zip(m.iter()))
            {
                let fd = fd_soft(u.discretizer(), x, n) * f64::from(up);
                let tol = 1e-3 * (1.0 + fd.abs());
                assert!(
                    (f64::from(g) - fd).abs() < tol,
                    "{unit}: backward {g} vs fd {fd} at x={x} n={n}"
                );
                // What the paper's units and the baselines are known to do
                // besides: a unit not named here (a researcher's sixth) gets
                // the finite-difference check above only.
                match unit {
                    // Soft units: the forward is the soft function itself.
                    UnitKind::Dru | UnitKind::Gs => {
                        assert_eq!(out, u.discretizer().soft(x, n));
                    }
                    // STE: identity backward.
                    UnitKind::Ste => assert_eq!(g, up),
                    // Straight-through units: the forward is the hard version at the same draw.
                    UnitKind::StDru | UnitKind::StGs => assert_eq!(out, heaviside(x + n)),
                    // The sender of the no-comm baseline speaks like STE (its channel is cut).
                    UnitKind::NoComm => assert_eq!((out, g), (heaviside(x), up)),
                    // Continuous: the forward is the soft function, in evaluation too.
                    UnitKind::Continuous => {
                        assert_eq!(out, sigmoid(x));
                        assert_eq!(u.forward_eval(xs.view(), &mut rng)[[0, 0]], sigmoid(xs[[0, 0]]));
                    }
                    #[allow(unreachable_patterns)]
                    _ => {}
                }
            }
        }
    }

    #[test]
    fn bad_parameters_are_clear_errors() {
        for (sigma, tau) in [
            (0.0, 1.0),
            (-1.0, 1.0),
            (f32::NAN, 1.0),
            (2.0, 0.0),
            (2.0, f32::INFINITY),
        ] {
            let e = UnitKind::Dru
                .build(UnitParams {
                    sigma,
                    tau,
                    ..UnitParams::default()
                })
                .unwrap_err()
                .to_string();
            assert!(e.contains("sigma") || e.contains("tau"), "{e}");
        }
        assert!(UnitKind::from_name("bogus").unwrap_err().to_string().contains("bogus"));
        assert_eq!(UnitKind::from_name("st-gs").unwrap(), UnitKind::StGs);
        assert_eq!(UnitKind::from_name("no-comm").unwrap(), UnitKind::NoComm);
    }

    #[test]
    fn only_the_no_comm_baseline_cuts_the_channel() {
        let flip = Channel::BitFlip { p: 0.5, k: 1 };
        for unit in UnitKind::ALL {
            let expected = if unit == UnitKind::NoComm { Channel::Cut } else { flip };
            assert_eq!(unit.channel(flip), expected, "{unit}");
        }
        assert!(UnitKind::PAPER.iter().all(|u| !u.is_baseline()));
    }
}
