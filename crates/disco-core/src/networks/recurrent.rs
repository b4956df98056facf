//! Recurrent networks: a GRU layer with an explicit cache and a hand-written
//! backward, a batch norm of one feature over groups of rows, and DIAL's
//! recurrent Q-network for the Switch Riddle (as DIAL's paper and code lay it out), all in the
//! flat-parameter style of the rest of [`crate::networks`].
//!
//! [`RecurrentNet`] is one network shared by every agent and every day, the
//! agent's index being one of its inputs (DIAL's parameter sharing). One
//! [`RecurrentNet::step`] is one day for a batch of rows (row = agent x
//! episode): the four inputs are embedded into `hidden` each and summed,
//!
//! `z = E_obs[in room] + E_agent[index] + E_prev[previous action] + relu(w_m BN(m) + b_m)`,
//!
//! then two GRU layers carry their own state from day to day, and a head
//! `linear -> ReLU -> linear` gives Q(None), Q(Tell) and the message logit.
//! Backpropagation through time is [`RecurrentNet::backward`] called from the
//! last day to the first, carrying the state's gradient between calls.
//!
//! The GRU is the original form (Cho et al. 2014), as DIAL's code writes it,
//! with six affine maps per layer (each with its own bias):
//! `u = sigmoid(x W_u + h U_u)`, `r = sigmoid(x W_r + h U_r)`,
//! `c = tanh(x W_c + (r * h) U_c)`, `h' = u * c + (1 - u) * h`.
//! The three input maps are one `n_in x 3H` matrix and the two hidden maps
//! one `H x 2H` matrix, so a layer costs three products.

use ndarray::{s, Array2, ArrayView2, ArrayViewMut2};
use rand::Rng as _;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::gemm::{matmul, Init};
use super::{add_column_sums, dispatch_simd, Embedding, Linear, SimdKernel};
use crate::error::{DiscoError, Result};
use crate::rng::Rng;

/// DIAL's initialisation of every GRU weight and bias: U(-0.08, 0.08).
pub const GRU_INIT: f32 = 0.08;

/// The batch norm's epsilon (Torch's and PyTorch's default).
pub const NORM_EPS: f32 = 1e-5;

/// e^x for f32 without a library call, so that loops of it vectorise: x =
/// n ln 2 + r with |r| <= ln 2 / 2 (n rounded to nearest by the 1.5 x 2^23
/// trick), e^r by its Taylor polynomial of degree 6 (relative error below
/// 2e-7), times 2^n built from its bits. Inputs are clamped to [-87, 87], where
/// 2^n stays a normal float. Plain IEEE operations in a fixed order, so every
/// build (SIMD or not) gives the same bits.
///
/// n's integer comes from the rounded sum's bits, not from a float-to-int
/// conversion: t = x log2(e) + 1.5 x 2^23 lies in [2^23, 2^24), where floats
/// are the integers with consecutive bit patterns, so t's bits minus those of
/// 1.5 x 2^23 are n exactly. The same bits as `n as i32` for every input
/// (all 2^32 were compared once), at about half the time in a vector loop: a
/// saturating `as` costs compares and blends per lane.
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 87.0);
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(t.to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(127) << 23)
}

/// The logistic sigmoid through [`exp_f32`].
#[inline(always)]
pub fn sigmoid_f32(x: f32) -> f32 {
    1.0 / (1.0 + exp_f32(-x))
}

/// tanh through [`exp_f32`]: 1 - 2 / (e^(2x) + 1) (absolute error below 1e-7).
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    1.0 - 2.0 / (exp_f32(2.0 * x) + 1.0)
}

fn view<'a>(p: &'a [f32], off: usize, rows: usize, cols: usize) -> ArrayView2<'a, f32> {
    ArrayView2::from_shape((rows, cols), &p[off..off + rows * cols]).expect("shape fits its slice")
}

fn view_mut<'a>(p: &'a mut [f32], off: usize, rows: usize, cols: usize) -> ArrayViewMut2<'a, f32> {
    ArrayViewMut2::from_shape((rows, cols), &mut p[off..off + rows * cols]).expect("shape fits its slice")
}

/// A GRU layer's parameters at offsets in a flat vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gru {
    /// Input width.
    pub n_in: usize,
    /// State width H.
    pub hidden: usize,
    /// `[W_u | W_r | W_c]`, n_in x 3H, and their biases.
    wx: usize,
    bx: usize,
    /// `[U_u | U_r]`, H x 2H, and their biases.
    uh: usize,
    bh: usize,
    /// `U_c`, H x H, and its bias.
    uc: usize,
    bc: usize,
}

/// One GRU step's cache: everything its backward needs.
#[derive(Debug, Clone)]
pub struct GruCache {
    /// The input (rows x n_in).
    pub x: Array2<f32>,
    /// The state before the step.
    pub h: Array2<f32>,
    /// The gates after activation: `[u | r | c]` (rows x 3H).
    gates: Array2<f32>,
    /// `r * h`.
    rh: Array2<f32>,
    /// The new state.
    pub h_new: Array2<f32>,
}

impl GruCache {
    /// A cache for `rows` rows.
    pub fn new(rows: usize, n_in: usize, hidden: usize) -> Self {
        Self {
            x: Array2::zeros((rows, n_in)),
            h: Array2::zeros((rows, hidden)),
            gates: Array2::zeros((rows, 3 * hidden)),
            rh: Array2::zeros((rows, hidden)),
            h_new: Array2::zeros((rows, hidden)),
        }
    }

    /// Rows the cache holds.
    pub fn rows(&self) -> usize {
        self.x.nrows()
    }
}

/// Work buffers of a GRU forward and backward (reused across steps).
#[derive(Debug, Clone)]
pub struct GruScratch {
    /// Hidden-map products (rows x 2H), then the candidate's hidden product.
    gh: Array2<f32>,
    gc: Array2<f32>,
    /// d(pre-activation gates), rows x 3H.
    dg: Array2<f32>,
    /// d(r * h).
    drh: Array2<f32>,
}

impl GruScratch {
    /// Buffers for `rows` rows of state width `hidden`.
    pub fn new(rows: usize, hidden: usize) -> Self {
        Self {
            gh: Array2::zeros((rows, 2 * hidden)),
            gc: Array2::zeros((rows, hidden)),
            dg: Array2::zeros((rows, 3 * hidden)),
            drh: Array2::zeros((rows, hidden)),
        }
    }

    fn fit(&mut self, rows: usize, hidden: usize) {
        if self.gh.nrows() != rows {
            *self = Self::new(rows, hidden);
        }
    }
}

impl Gru {
    /// A layer whose parameters start at `*offset`; advances the offset.
    pub fn alloc(offset: &mut usize, n_in: usize, hidden: usize) -> Self {
        let mut take = |n: usize| {
            let o = *offset;
            *offset += n;
            o
        };
        let h = hidden;
        Self {
            n_in,
            hidden,
            wx: take(n_in * 3 * h),
            bx: take(3 * h),
            uh: take(h * 2 * h),
            bh: take(2 * h),
            uc: take(h * h),
            bc: take(h),
        }
    }

    /// Parameters of one layer: six affine maps.
    pub fn n_params(&self) -> usize {
        let h = self.hidden;
        3 * (self.n_in * h + h) + 3 * (h * h + h)
    }

    /// Every weight and bias U(-0.08, 0.08), DIAL's initialisation.
    pub fn init(&self, p: &mut [f32], rng: &mut Rng) {
        for v in &mut p[self.wx..self.wx + self.n_params()] {
            *v = rng.random_range(-GRU_INIT..GRU_INIT);
        }
    }

    /// One step from `cache.x` and `cache.h` (already filled): the gates and the new state.
    pub fn forward(&self, p: &[f32], cache: &mut GruCache, scratch: &mut GruScratch) {
        let h = self.hidden;
        let rows = cache.rows();
        scratch.fit(rows, h);
        let bias = |off: usize, w: usize| Init::Bias(&p[off..off + w]);
        let wx = view(p, self.wx, self.n_in, 3 * h);
        matmul(
            cache.x.view(),
            wx,
            &mut cache.gates.view_mut(),
            bias(self.bx, 3 * h),
            false,
        );
        let uh = view(p, self.uh, h, 2 * h);
        matmul(
            cache.h.view(),
            uh,
            &mut scratch.gh.view_mut(),
            bias(self.bh, 2 * h),
            false,
        );
        let gates = cache.gates.as_slice_mut().expect("row-major");
        let gh = scratch.gh.as_slice().expect("row-major");
        let hv = cache.h.as_slice().expect("row-major");
        let rh = cache.rh.as_slice_mut().expect("row-major");
        dispatch_simd(UpdateResetGates { h, gates, gh, hv, rh });
        matmul(
            cache.rh.view(),
            view(p, self.uc, h, h),
            &mut scratch.gc.view_mut(),
            Init::Zero,
            false,
        );
        let bc = &p[self.bc..self.bc + h];
        let gc = scratch.gc.as_slice().expect("row-major");
        let out = cache.h_new.as_slice_mut().expect("row-major");
        dispatch_simd(Candidate {
            h,
            gates,
            hv,
            gc,
            bc,
            out,
        });
    }

    /// Backward of one step: adds the parameters' gradient to `g`, writes
    /// dL/dx into `dx` (when given) and dL/dh (the previous state) into `dh`.
    pub fn backward(
        &self,
        p: &[f32],
        cache: &GruCache,
        dh_new: ArrayView2<f32>,
        g: &mut [f32],
        scratch: &mut GruScratch,
        (dx, dh): (Option<&mut Array2<f32>>, &mut Array2<f32>),
    ) {
        let h = self.hidden;
        let rows = cache.rows();
        scratch.fit(rows, h);
        // Through h' = u c + (1 - u) h and c = tanh(.): d(pre-u), d(pre-c), and dh's direct part.
        let gates = cache.gates.as_slice().expect("row-major");
        let hv = cache.h.as_slice().expect("row-major");
        let dhn = dh_new.as_slice().expect("row-major");
        dispatch_simd(GateGrads {
            h,
            gates,
            hv,
            dhn,
            dg: scratch.dg.as_slice_mut().expect("row-major"),
            dh: dh.as_slice_mut().expect("row-major"),
        });
        // The candidate's hidden map: d(r h) = d(pre-c) U_c^T, then the reset gate.
        let dc = scratch.dg.slice(s![.., 2 * h..]);
        matmul(
            dc,
            view(p, self.uc, h, h).t(),
            &mut scratch.drh.view_mut(),
            Init::Zero,
            false,
        );
        matmul(cache.rh.t(), dc, &mut view_mut(g, self.uc, h, h), Init::Keep, false);
        add_column_sums(&mut g[self.bc..self.bc + h], dc);
        dispatch_simd(ResetGrads {
            h,
            gates,
            hv,
            drh: scratch.drh.as_slice().expect("row-major"),
            dg: scratch.dg.as_slice_mut().expect("row-major"),
            dh: dh.as_slice_mut().expect("row-major"),
        });
        // The input maps (all three gates) and the hidden maps (u and r).
        let dg = scratch.dg.view();
        let dgh = dg.slice(s![.., ..2 * h]);
        let wx = self.wx;
        matmul(
            cache.x.t(),
            dg,
            &mut view_mut(g, wx, self.n_in, 3 * h),
            Init::Keep,
            false,
        );
        add_column_sums(&mut g[self.bx..self.bx + 3 * h], dg);
        matmul(cache.h.t(), dgh, &mut view_mut(g, self.uh, h, 2 * h), Init::Keep, false);
        add_column_sums(&mut g[self.bh..self.bh + 2 * h], dgh);
        matmul(
            dgh,
            view(p, self.uh, h, 2 * h).t(),
            &mut dh.view_mut(),
            Init::Keep,
            false,
        );
        if let Some(dx) = dx {
            let w = view(p, self.wx, self.n_in, 3 * h);
            matmul(dg, w.t(), &mut dx.view_mut(), Init::Zero, false);
        }
    }
}

/// The GRU forward's gates: u and r = sigmoid(x W + h U + b), then r h, row
/// by row (a [`SimdKernel`]).
struct UpdateResetGates<'a> {
    h: usize,
    gates: &'a mut [f32],
    gh: &'a [f32],
    hv: &'a [f32],
    rh: &'a mut [f32],
}

impl SimdKernel for UpdateResetGates<'_> {
    #[inline(always)]
    fn run(self) {
        let h = self.h;
        for r in 0..self.hv.len() / h {
            let g = &mut self.gates[r * 3 * h..(r + 1) * 3 * h];
            let ghr = &self.gh[r * 2 * h..(r + 1) * 2 * h];
            for (gv, &x) in g[..2 * h].iter_mut().zip(ghr) {
                *gv = sigmoid_f32(*gv + x);
            }
            let resets = &g[h..2 * h];
            let rhr = &mut self.rh[r * h..(r + 1) * h];
            for ((o, &reset), &hj) in rhr.iter_mut().zip(resets).zip(&self.hv[r * h..(r + 1) * h]) {
                *o = reset * hj;
            }
        }
    }
}

/// The GRU forward's candidate c = tanh(x W_c + (r h) U_c + b) and the new
/// state h' = u c + (1 - u) h, row by row (a [`SimdKernel`]).
struct Candidate<'a> {
    h: usize,
    gates: &'a mut [f32],
    hv: &'a [f32],
    gc: &'a [f32],
    bc: &'a [f32],
    out: &'a mut [f32],
}

impl SimdKernel for Candidate<'_> {
    #[inline(always)]
    fn run(self) {
        let h = self.h;
        for r in 0..self.hv.len() / h {
            let g = &mut self.gates[r * 3 * h..(r + 1) * 3 * h];
            let (u, c) = g.split_at_mut(2 * h);
            let hr = &self.hv[r * h..(r + 1) * h];
            let gcr = &self.gc[r * h..(r + 1) * h];
            let o = &mut self.out[r * h..(r + 1) * h];
            for j in 0..h {
                let cj = tanh_f32(c[j] + gcr[j] + self.bc[j]);
                c[j] = cj;
                o[j] = u[j] * cj + (1.0 - u[j]) * hr[j];
            }
        }
    }
}

/// The GRU backward through h' = u c + (1 - u) h and c = tanh(.): d(pre-u),
/// d(pre-c) and dh's direct part, row by row (a [`SimdKernel`]).
struct GateGrads<'a> {
    h: usize,
    gates: &'a [f32],
    hv: &'a [f32],
    dhn: &'a [f32],
    dg: &'a mut [f32],
    dh: &'a mut [f32],
}

impl SimdKernel for GateGrads<'_> {
    #[inline(always)]
    fn run(self) {
        let h = self.h;
        let rows = self.hv.len() / h;
        for r in 0..rows {
            let gt = &self.gates[r * 3 * h..(r + 1) * 3 * h];
            let d = &mut self.dg[r * 3 * h..(r + 1) * 3 * h];
            let (hr, dnr) = (&self.hv[r * h..(r + 1) * h], &self.dhn[r * h..(r + 1) * h]);
            let dhr = &mut self.dh[r * h..(r + 1) * h];
            for j in 0..h {
                let (u, c, dj) = (gt[j], gt[2 * h + j], dnr[j]);
                d[j] = dj * (c - hr[j]) * u * (1.0 - u);
                d[2 * h + j] = dj * u * (1.0 - c * c);
                dhr[j] = dj * (1.0 - u);
            }
        }
    }
}

/// The GRU backward through the reset gate: d(pre-r) from d(r h), and dh's
/// part through r h (a [`SimdKernel`]).
struct ResetGrads<'a> {
    h: usize,
    gates: &'a [f32],
    hv: &'a [f32],
    drh: &'a [f32],
    dg: &'a mut [f32],
    dh: &'a mut [f32],
}

impl SimdKernel for ResetGrads<'_> {
    #[inline(always)]
    fn run(self) {
        let h = self.h;
        let rows = self.hv.len() / h;
        for r in 0..rows {
            let gt = &self.gates[r * 3 * h + h..r * 3 * h + 2 * h];
            let d = &mut self.dg[r * 3 * h + h..r * 3 * h + 2 * h];
            let (hr, drr) = (&self.hv[r * h..(r + 1) * h], &self.drh[r * h..(r + 1) * h]);
            let dhr = &mut self.dh[r * h..(r + 1) * h];
            for j in 0..h {
                let reset = gt[j];
                d[j] = drr[j] * hr[j] * reset * (1.0 - reset);
                dhr[j] += drr[j] * reset;
            }
        }
    }
}

/// A batch norm of one feature whose statistics are taken over each group of
/// `group` consecutive rows (one agent's episodes of a batch), with a learned
/// scale and shift; the biased variance, as batch norm trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MessageNorm {
    gamma: usize,
    beta: usize,
}

impl MessageNorm {
    /// Scale and shift at `*offset`.
    pub fn alloc(offset: &mut usize) -> Self {
        let gamma = *offset;
        *offset += 2;
        Self { gamma, beta: gamma + 1 }
    }

    /// `y = gamma (m - mean) / sqrt(var + eps) + beta` per group; keeps the
    /// normalised values and each group's 1 / sqrt(var + eps) for backward.
    pub fn forward(&self, p: &[f32], m: &[f32], group: usize, xhat: &mut [f32], inv_std: &mut Vec<f32>, y: &mut [f32]) {
        let (gamma, beta) = (p[self.gamma], p[self.beta]);
        inv_std.clear();
        for ((mc, xc), yc) in m.chunks(group).zip(xhat.chunks_mut(group)).zip(y.chunks_mut(group)) {
            let n = mc.len() as f32;
            let mean = mc.iter().sum::<f32>() / n;
            let var = mc.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
            let is = 1.0 / (var + NORM_EPS).sqrt();
            inv_std.push(is);
            for ((&v, x), out) in mc.iter().zip(xc.iter_mut()).zip(yc.iter_mut()) {
                *x = (v - mean) * is;
                *out = gamma * *x + beta;
            }
        }
    }

    /// Backward: adds dL/dgamma and dL/dbeta to `g`; writes dL/dm.
    /// `(xhat, inv_std, group)` are the forward's normalised values, its
    /// groups' 1 / sqrt(var + eps) and the group size.
    pub fn backward(
        &self,
        p: &[f32],
        (xhat, inv_std, group): (&[f32], &[f32], usize),
        dy: &[f32],
        g: &mut [f32],
        dm: &mut [f32],
    ) {
        let gamma = p[self.gamma];
        for (((xc, dc), out), &is) in xhat
            .chunks(group)
            .zip(dy.chunks(group))
            .zip(dm.chunks_mut(group))
            .zip(inv_std)
        {
            let n = xc.len() as f32;
            let sum_d: f32 = dc.iter().sum();
            let sum_dx: f32 = dc.iter().zip(xc).map(|(d, x)| d * x).sum();
            g[self.gamma] += sum_dx;
            g[self.beta] += sum_d;
            for ((o, &d), &x) in out.iter_mut().zip(dc).zip(xc) {
                *o = gamma * is * (d - sum_d / n - x * sum_dx / n);
            }
        }
    }
}

/// The shape of a [`RecurrentNet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecurrentSpec {
    /// Values of the observation (the Switch: in the room or not).
    pub observations: usize,
    /// Agents, one row each of the index table.
    pub agents: usize,
    /// Codes of the previous action (the Switch: day 1, None, Tell, and a row DIAL's code never uses).
    pub previous: usize,
    /// Width of every embedding, GRU state and the head's hidden layer.
    pub hidden: usize,
    /// GRU layers.
    pub layers: usize,
    /// Outputs (the Switch: Q(None), Q(Tell), the message logit).
    pub outputs: usize,
}

impl RecurrentSpec {
    /// Validates the shape.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("observations", self.observations),
            ("agents", self.agents),
            ("previous", self.previous),
            ("a-hidden", self.hidden),
            ("layers", self.layers),
            ("outputs", self.outputs),
        ] {
            if v == 0 {
                return Err(DiscoError::invalid(name, v, "a recurrent network needs at least 1"));
            }
        }
        Ok(())
    }
}

/// One day's inputs for a batch of rows.
#[derive(Debug, Clone, Copy)]
pub struct RecurrentInput<'a> {
    /// Observation index per row.
    pub obs: &'a [usize],
    /// Agent index per row.
    pub agent: &'a [usize],
    /// Previous-action code per row.
    pub previous: &'a [usize],
    /// The received message per row (one real number).
    pub message: &'a [f32],
    /// Rows per batch-norm group.
    pub group: usize,
}

/// The recurrent state of a batch: one `rows x hidden` matrix per GRU layer.
#[derive(Debug, Clone, PartialEq)]
pub struct RecurrentState {
    /// Per layer.
    pub h: Vec<Array2<f32>>,
}

impl RecurrentState {
    /// Zeros (day 1).
    pub fn zeros(spec: &RecurrentSpec, rows: usize) -> Self {
        Self {
            h: vec![Array2::zeros((rows, spec.hidden)); spec.layers],
        }
    }

    /// Sets every value to 0.
    pub fn clear(&mut self) {
        self.h.iter_mut().for_each(|h| h.fill(0.0));
    }
}

/// One day's cache of a [`RecurrentNet`] step.
#[derive(Debug, Clone)]
pub struct StepCache {
    obs: Vec<usize>,
    agent: Vec<usize>,
    previous: Vec<usize>,
    group: usize,
    xhat: Vec<f32>,
    inv_std: Vec<f32>,
    /// The message branch before its ReLU.
    msg_pre: Array2<f32>,
    gru: Vec<GruCache>,
    head_pre: Array2<f32>,
    head_act: Array2<f32>,
    /// The outputs (rows x outputs).
    pub out: Array2<f32>,
}

impl StepCache {
    /// A cache for `rows` rows.
    pub fn new(spec: &RecurrentSpec, rows: usize) -> Self {
        let h = spec.hidden;
        Self {
            obs: vec![0; rows],
            agent: vec![0; rows],
            previous: vec![0; rows],
            group: rows.max(1),
            xhat: vec![0.0; rows],
            inv_std: Vec::new(),
            msg_pre: Array2::zeros((rows, h)),
            gru: (0..spec.layers).map(|_| GruCache::new(rows, h, h)).collect(),
            head_pre: Array2::zeros((rows, h)),
            head_act: Array2::zeros((rows, h)),
            out: Array2::zeros((rows, spec.outputs)),
        }
    }

    /// Rows the cache holds.
    pub fn rows(&self) -> usize {
        self.out.nrows()
    }

    /// Which ReLUs were on (message branch, then head): a finite difference
    /// across a change of this pattern crosses a kink.
    pub fn relu_pattern(&self) -> Vec<bool> {
        self.msg_pre
            .iter()
            .chain(self.head_pre.iter())
            .map(|&v| v > 0.0)
            .collect()
    }
}

/// Work buffers of a [`RecurrentNet`]'s steps and backward passes.
#[derive(Debug, Clone)]
pub struct RecurrentScratch {
    gru: GruScratch,
    norm: Vec<f32>,
    d_above: Array2<f32>,
    d_below: Array2<f32>,
    d_h: Array2<f32>,
}

impl RecurrentScratch {
    /// Buffers for `rows` rows.
    pub fn new(spec: &RecurrentSpec, rows: usize) -> Self {
        Self {
            gru: GruScratch::new(rows, spec.hidden),
            norm: vec![0.0; rows],
            d_above: Array2::zeros((rows, spec.hidden)),
            d_below: Array2::zeros((rows, spec.hidden)),
            d_h: Array2::zeros((rows, spec.hidden)),
        }
    }
}

/// DIAL's recurrent Q-network (module doc), parameters in one flat vector.
#[derive(Debug, Clone)]
pub struct RecurrentNet {
    spec: RecurrentSpec,
    /// Every parameter.
    pub params: Vec<f32>,
    e_obs: Embedding,
    e_agent: Embedding,
    e_prev: Embedding,
    norm: MessageNorm,
    /// The message branch's linear map 1 -> H (weights, then biases).
    msg: Linear,
    gru: Vec<Gru>,
    head: Linear,
    out: Linear,
}

impl RecurrentNet {
    /// A fresh network: embeddings N(0, 1) (Torch's lookup tables), GRUs
    /// U(-0.08, 0.08), linear maps U(+-1/sqrt(fan_in)), the norm's scale 1 and shift 0.
    pub fn new(spec: RecurrentSpec, rng: &mut Rng) -> Result<Self> {
        spec.check()?;
        let h = spec.hidden;
        let mut off = 0;
        let e_obs = Embedding::alloc(&mut off, spec.observations, h);
        let e_agent = Embedding::alloc(&mut off, spec.agents, h);
        let e_prev = Embedding::alloc(&mut off, spec.previous, h);
        let norm = MessageNorm::alloc(&mut off);
        let msg = Linear::alloc(&mut off, 1, h, true);
        let gru: Vec<Gru> = (0..spec.layers).map(|_| Gru::alloc(&mut off, h, h)).collect();
        let head = Linear::alloc(&mut off, h, h, true);
        let out = Linear::alloc(&mut off, h, spec.outputs, true);
        let mut params = vec![0.0; off];
        let tables = e_obs.w..e_obs.w + (spec.observations + spec.agents + spec.previous) * h;
        for v in &mut params[tables] {
            *v = rng.sample(StandardNormal);
        }
        params[norm.gamma] = 1.0;
        msg.init(&mut params, 1, rng);
        gru.iter().for_each(|g| g.init(&mut params, rng));
        head.init(&mut params, h, rng);
        out.init(&mut params, h, rng);
        Ok(Self {
            spec,
            params,
            e_obs,
            e_agent,
            e_prev,
            norm,
            msg,
            gru,
            head,
            out,
        })
    }

    /// The network's shape.
    pub fn spec(&self) -> &RecurrentSpec {
        &self.spec
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// A zero gradient of the parameters' layout.
    pub fn zero_grad(&self) -> Vec<f32> {
        vec![0.0; self.params.len()]
    }

    /// Copies another network's parameters (a target update).
    pub fn copy_from(&mut self, other: &RecurrentNet) {
        self.params.copy_from_slice(&other.params);
    }

    /// A copy of these parameters in another network of the same shape.
    pub fn with_params(&self, params: Vec<f32>) -> Result<Self> {
        if params.len() != self.params.len() {
            return Err(DiscoError::invalid(
                "params",
                params.len(),
                format!("this network has {} parameters", self.params.len()),
            ));
        }
        Ok(Self { params, ..self.clone() })
    }

    /// The multiply-adds of one step for `rows` rows (forward): the GRUs'
    /// six maps, the head; gathers and element-wise work not counted.
    pub fn step_macs(&self, rows: usize) -> u64 {
        let h = self.spec.hidden as u64;
        let grus = self.spec.layers as u64 * 6 * h * h;
        rows as u64 * (grus + h * h + h * self.spec.outputs as u64)
    }

    /// One day for a batch: fills `cache` (its inputs, every intermediate,
    /// `cache.out`) and advances `state`.
    pub fn step(
        &self,
        inp: RecurrentInput<'_>,
        state: &mut RecurrentState,
        cache: &mut StepCache,
        scratch: &mut RecurrentScratch,
    ) {
        let rows = inp.obs.len();
        if cache.rows() != rows {
            *cache = StepCache::new(&self.spec, rows);
        }
        if scratch.norm.len() != rows {
            *scratch = RecurrentScratch::new(&self.spec, rows);
        }
        let p = &self.params[..];
        cache.obs.copy_from_slice(inp.obs);
        cache.agent.copy_from_slice(inp.agent);
        cache.previous.copy_from_slice(inp.previous);
        cache.group = inp.group.max(1);
        self.embed(p, inp.message, cache, scratch);
        for (l, gru) in self.gru.iter().enumerate() {
            if l > 0 {
                let (lower, upper) = cache.gru.split_at_mut(l);
                upper[0].x.assign(&lower[l - 1].h_new);
            }
            let c = &mut cache.gru[l];
            c.h.assign(&state.h[l]);
            gru.forward(p, c, &mut scratch.gru);
            state.h[l].assign(&c.h_new);
        }
        let top = &cache.gru[self.gru.len() - 1].h_new;
        self.head.forward_into(p, top.view(), &mut cache.head_pre, false);
        cache.head_act.assign(&cache.head_pre);
        cache.head_act.mapv_inplace(|v| v.max(0.0));
        self.out.forward_into(p, cache.head_act.view(), &mut cache.out, false);
    }

    /// The summed embeddings into the first GRU's input.
    fn embed(&self, p: &[f32], message: &[f32], cache: &mut StepCache, scratch: &mut RecurrentScratch) {
        let group = cache.group;
        self.norm.forward(
            p,
            message,
            group,
            &mut cache.xhat,
            &mut cache.inv_std,
            &mut scratch.norm,
        );
        let w = &p[self.msg.w..self.msg.w + self.spec.hidden];
        let b = &p[self.msg.b.expect("the message map has a bias")..][..self.spec.hidden];
        let z = &mut cache.gru[0].x;
        for (r, &m) in scratch.norm.iter().enumerate() {
            let pre = cache.msg_pre.row_mut(r).into_slice().expect("row-major");
            let zr = z.row_mut(r).into_slice().expect("row-major");
            for j in 0..w.len() {
                pre[j] = w[j] * m + b[j];
                zr[j] = pre[j].max(0.0);
            }
        }
        self.e_obs.forward_add(p, &cache.obs, z);
        self.e_agent.forward_add(p, &cache.agent, z);
        self.e_prev.forward_add(p, &cache.previous, z);
    }

    /// Backward of one day: `d_out` is dL/d(outputs) of this day, `d_state`
    /// holds dL/d(state after this day) and becomes dL/d(state before it);
    /// adds the parameters' gradient to `g` and writes dL/d(message) per row.
    pub fn backward(
        &self,
        cache: &StepCache,
        d_out: ArrayView2<f32>,
        d_state: &mut RecurrentState,
        g: &mut [f32],
        scratch: &mut RecurrentScratch,
        d_message: &mut [f32],
    ) {
        let p = &self.params[..];
        let top = self.gru.len() - 1;
        let mut d_pre = self
            .out
            .backward(p, cache.head_act.view(), d_out, g, true)
            .expect("asked for dx");
        d_pre.zip_mut_with(&cache.head_pre, |d, &v| *d = if v > 0.0 { *d } else { 0.0 });
        let d_top = self
            .head
            .backward(p, cache.gru[top].h_new.view(), d_pre.view(), g, true)
            .expect("asked for dx");
        scratch.d_above.assign(&d_top);
        for l in (0..self.gru.len()).rev() {
            scratch.d_above += &d_state.h[l];
            let RecurrentScratch {
                gru,
                d_above,
                d_below,
                d_h,
                ..
            } = scratch;
            self.gru[l].backward(p, &cache.gru[l], d_above.view(), g, gru, (Some(d_below), d_h));
            d_state.h[l].assign(d_h);
            std::mem::swap(d_above, d_below);
        }
        // scratch.d_above now holds dL/dz.
        self.embed_backward(p, cache, g, scratch, d_message);
    }

    fn embed_backward(
        &self,
        p: &[f32],
        cache: &StepCache,
        g: &mut [f32],
        scratch: &mut RecurrentScratch,
        d_message: &mut [f32],
    ) {
        let dz = scratch.d_above.view();
        self.e_obs.backward(&cache.obs, dz, g);
        self.e_agent.backward(&cache.agent, dz, g);
        self.e_prev.backward(&cache.previous, dz, g);
        let h = self.spec.hidden;
        let (wo, bo) = (self.msg.w, self.msg.b.expect("the message map has a bias"));
        let w = p[wo..wo + h].to_vec();
        for (r, d_norm) in scratch.norm.iter_mut().enumerate() {
            let pre = cache.msg_pre.row(r);
            let dzr = dz.row(r);
            let mut acc = 0.0;
            for j in 0..h {
                let d = if pre[j] > 0.0 { dzr[j] } else { 0.0 };
                g[wo + j] += d * cache.xhat[r] * p[self.norm.gamma] + d * p[self.norm.beta];
                g[bo + j] += d;
                acc += d * w[j];
            }
            *d_norm = acc;
        }
        self.norm.backward(
            p,
            (&cache.xhat, &cache.inv_std, cache.group),
            &scratch.norm,
            g,
            d_message,
        );
    }
}

#[cfg(test)]
mod tests;
