//! Optimisers and what acts on a whole gradient: Adam, RMSprop and SGD, the
//! norm and value clips, target updates.

use super::*;

/// theta_target <- tau theta + (1 - tau) theta_target, element by element.
pub fn soft_update(target: &mut [f32], online: &[f32], tau: f32) {
    for (t, &o) in target.iter_mut().zip(online) {
        *t = tau * o + (1.0 - tau) * *t;
    }
}

/// Lanes of [`sum_of_squares`]: four AVX-512 registers of partial sums (one would wait on its own additions).
pub(super) const SUM_LANES: usize = 64;

/// The sum of `v * v` over `g` as 64 interleaved partial sums (lane l adds
/// elements l, l + 64, ...), combined pairwise at the end. Every lane does the
/// same IEEE operations in the same order on every instruction set, so the
/// result does not depend on which one runs; a sequential sum would be a chain
/// of 40k dependent additions (about 10% of a Complex Matrix iteration).
pub fn sum_of_squares(g: &[f32]) -> f32 {
    let mut acc = [0.0f32; SUM_LANES];
    let (chunks, rest) = g.as_chunks::<SUM_LANES>();
    dispatch_simd(LaneSquares { acc: &mut acc, chunks });
    for (a, &v) in acc.iter_mut().zip(rest) {
        *a += v * v;
    }
    let mut width = SUM_LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            acc[l] += acc[l + width];
        }
    }
    acc[0]
}

/// The lane-parallel part of [`sum_of_squares`] (a [`SimdKernel`]).
pub(super) struct LaneSquares<'a> {
    pub(super) acc: &'a mut [f32; SUM_LANES],
    pub(super) chunks: &'a [[f32; SUM_LANES]],
}

impl SimdKernel for LaneSquares<'_> {
    #[inline(always)]
    fn run(self) {
        // In registers for the loop, not through the reference.
        let mut lanes = *self.acc;
        for c in self.chunks {
            for l in 0..SUM_LANES {
                lanes[l] += c[l] * c[l];
            }
        }
        *self.acc = lanes;
    }
}

/// Scales `g` so that its L2 norm is at most `max_norm`; returns the norm before.
pub fn clip_grad_norm(g: &mut [f32], max_norm: f32) -> f32 {
    let norm = sum_of_squares(g).sqrt();
    if norm > max_norm && norm > 0.0 {
        let s = max_norm / norm;
        dispatch_simd(|| g.iter_mut().for_each(|v| *v *= s));
    }
    norm
}

/// Clamps every component of `g` to [-max_abs, max_abs] (DIAL's own clipping).
pub fn clip_grad_value(g: &mut [f32], max_abs: f32) {
    dispatch_simd(|| g.iter_mut().for_each(|v| *v = v.clamp(-max_abs, max_abs)));
}

/// How `--grad-clip` limits a gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClipMode {
    /// Scale the whole gradient to a global L2 norm of at most the limit.
    Norm,
    /// Clamp every component to [-limit, limit] (DIAL's code).
    Value,
}

crate::named::named!(ClipMode, "clip", [Norm => "norm", Value => "value"]);

impl ClipMode {
    /// Applies the clip (a limit of 0 disables it).
    pub fn apply(self, g: &mut [f32], limit: f32) {
        if limit <= 0.0 {
            return;
        }
        match self {
            ClipMode::Norm => {
                clip_grad_norm(g, limit);
            }
            ClipMode::Value => clip_grad_value(g, limit),
        }
    }
}

/// Which optimizer trains the networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OptimizerKind {
    /// Adam (beta1 0.9, beta2 0.999, eps 1e-8).
    Adam,
    /// RMSprop (alpha 0.99, eps 1e-8), DIAL's optimizer.
    Rmsprop,
    /// Plain stochastic gradient descent (no momentum).
    Sgd,
}

crate::named::named!(OptimizerKind, "optimizer", [Adam => "adam", Rmsprop => "rmsprop", Sgd => "sgd"]);

/// An optimizer's state for one flat parameter vector.
#[derive(Debug, Clone)]
pub enum Optimizer {
    /// Adam with bias correction.
    Adam {
        /// Learning rate.
        lr: f32,
        /// The constant added to the root of the second moment.
        eps: f32,
        /// First moments.
        m: Vec<f32>,
        /// Second moments.
        v: Vec<f32>,
        /// Steps taken.
        t: i32,
    },
    /// RMSprop without momentum.
    Rmsprop {
        /// Learning rate.
        lr: f32,
        /// Running mean of squared gradients.
        v: Vec<f32>,
    },
    /// SGD, with PyTorch's momentum when `momentum > 0`: buf <- momentum
    /// buf + g, params -= lr buf (plain SGD, params -= lr g, at 0).
    Sgd {
        /// Learning rate.
        lr: f32,
        /// The momentum (0: plain SGD).
        momentum: f32,
        /// The momentum buffer (empty for plain SGD).
        buf: Vec<f32>,
    },
}

/// What an optimizer takes beyond its kind and learning rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimizerParams {
    /// Adam's epsilon.
    pub adam_eps: f32,
    /// SGD's momentum.
    pub momentum: f32,
}

impl Default for OptimizerParams {
    /// Adam's epsilon 1e-8, no momentum.
    fn default() -> Self {
        Self {
            adam_eps: OPT_EPS,
            momentum: 0.0,
        }
    }
}

impl Optimizer {
    /// A fresh optimizer for `n` parameters (Adam's epsilon 1e-8, no momentum).
    pub fn new(kind: OptimizerKind, lr: f32, n: usize) -> Self {
        Self::with_params(kind, lr, n, OptimizerParams::default())
    }

    /// A fresh optimizer for `n` parameters with `params`' epsilon and momentum.
    pub fn with_params(kind: OptimizerKind, lr: f32, n: usize, params: OptimizerParams) -> Self {
        match kind {
            OptimizerKind::Adam => Optimizer::Adam {
                lr,
                eps: params.adam_eps,
                m: vec![0.0; n],
                v: vec![0.0; n],
                t: 0,
            },
            OptimizerKind::Rmsprop => Optimizer::Rmsprop { lr, v: vec![0.0; n] },
            OptimizerKind::Sgd => Optimizer::Sgd {
                lr,
                momentum: params.momentum,
                buf: if params.momentum > 0.0 {
                    vec![0.0; n]
                } else {
                    Vec::new()
                },
            },
        }
    }

    /// One step: params -= update(g).
    pub fn step(&mut self, params: &mut [f32], g: &[f32]) {
        match self {
            Optimizer::Adam { lr, eps, m, v, t } => {
                let k = AdamStep::next(*lr, *eps, t);
                dispatch_simd(AdamKernel { k: &k, params, g, m, v });
            }
            Optimizer::Rmsprop { lr, v } => {
                let lr = *lr;
                dispatch_simd(RmspropKernel { lr, params, g, v });
            }
            Optimizer::Sgd { lr, momentum, buf } => {
                let (lr, mu) = (*lr, *momentum);
                if buf.is_empty() {
                    dispatch_simd(|| params.iter_mut().zip(g).for_each(|(p, &gi)| *p -= lr * gi));
                } else {
                    dispatch_simd(|| {
                        for ((p, &gi), b) in params.iter_mut().zip(g).zip(buf.iter_mut()) {
                            *b = flush(mu * *b + gi);
                            *p -= lr * *b;
                        }
                    });
                }
            }
        }
    }
}

impl Optimizer {
    /// [`Optimizer::step`], then `g` set to zeros: the same parameters and
    /// state, bit for bit; Adam clears each gradient element in the pass that
    /// reads it, which saves the trainer a pass over the gradient before its
    /// next backward (the step's zeroing, 2-3% of a Complex Matrix iteration).
    pub fn step_and_clear(&mut self, params: &mut [f32], g: &mut [f32]) {
        match self {
            Optimizer::Adam { lr, eps, m, v, t } => {
                let k = AdamStep::next(*lr, *eps, t);
                dispatch_simd(AdamClearingKernel { k: &k, params, g, m, v });
            }
            _ => {
                self.step(params, g);
                g.fill(0.0);
            }
        }
    }
}

/// Adam's per-step constants.
pub(super) struct AdamStep {
    pub(super) b1: f32,
    pub(super) b2: f32,
    /// lr / (1 - b1^t)
    pub(super) step: f32,
    /// 1 / sqrt(1 - b2^t)
    pub(super) inv_c2s: f32,
    /// The constant added to the root of the second moment.
    pub(super) eps: f32,
}

impl AdamStep {
    /// The constants of the step after `*t` steps (which it counts).
    fn next(lr: f32, eps: f32, t: &mut i32) -> Self {
        const B1: f32 = 0.9;
        const B2: f32 = 0.999;
        *t += 1;
        AdamStep {
            b1: B1,
            b2: B2,
            step: lr / (1.0 - B1.powi(*t)),
            inv_c2s: 1.0 / (1.0 - B2.powi(*t)).sqrt(),
            eps,
        }
    }

    /// One element's update: its moments, then its parameter.
    #[inline(always)]
    fn apply(&self, p: &mut f32, gi: f32, mi: &mut f32, vi: &mut f32) {
        *mi = flush(self.b1 * *mi + (1.0 - self.b1) * gi);
        *vi = flush(self.b2 * *vi + (1.0 - self.b2) * gi * gi);
        *p -= self.step * *mi / (vi.sqrt() * self.inv_c2s + self.eps);
    }
}

/// Adam's and RMSprop's default epsilon.
pub const OPT_EPS: f32 = 1e-8;

/// Moments below this are set to 0: moments of parameters whose gradient is 0
/// (embedding rows of numbers not in the batch) decay geometrically into
/// subnormal floats, which cost the CPU ~100x per operation. At this size they
/// move no parameter by more than 1e-22 x lr.
pub(super) const FLUSH: f32 = 1e-30;

#[inline(always)]
pub(super) fn flush(v: f32) -> f32 {
    if v.abs() < FLUSH {
        0.0
    } else {
        v
    }
}

/// One Adam step over a flat vector (a [`SimdKernel`]).
pub(super) struct AdamKernel<'a> {
    pub(super) k: &'a AdamStep,
    pub(super) params: &'a mut [f32],
    pub(super) g: &'a [f32],
    pub(super) m: &'a mut [f32],
    pub(super) v: &'a mut [f32],
}

impl SimdKernel for AdamKernel<'_> {
    #[inline(always)]
    fn run(self) {
        let k = self.k;
        for (((p, &gi), mi), vi) in self
            .params
            .iter_mut()
            .zip(self.g)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            k.apply(p, gi, mi, vi);
        }
    }
}

/// [`AdamKernel`] that also sets each gradient element to zero once read.
pub(super) struct AdamClearingKernel<'a> {
    pub(super) k: &'a AdamStep,
    pub(super) params: &'a mut [f32],
    pub(super) g: &'a mut [f32],
    pub(super) m: &'a mut [f32],
    pub(super) v: &'a mut [f32],
}

impl SimdKernel for AdamClearingKernel<'_> {
    #[inline(always)]
    fn run(self) {
        let k = self.k;
        for (((p, gi), mi), vi) in self
            .params
            .iter_mut()
            .zip(self.g.iter_mut())
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            k.apply(p, *gi, mi, vi);
            *gi = 0.0;
        }
    }
}

/// One RMSprop step over a flat vector (a [`SimdKernel`]).
pub(super) struct RmspropKernel<'a> {
    pub(super) lr: f32,
    pub(super) params: &'a mut [f32],
    pub(super) g: &'a [f32],
    pub(super) v: &'a mut [f32],
}

impl SimdKernel for RmspropKernel<'_> {
    #[inline(always)]
    fn run(self) {
        const ALPHA: f32 = 0.99;
        for ((p, &gi), vi) in self.params.iter_mut().zip(self.g).zip(self.v.iter_mut()) {
            *vi = flush(ALPHA * *vi + (1.0 - ALPHA) * gi * gi);
            *p -= self.lr * gi / (vi.sqrt() + OPT_EPS);
        }
    }
}
