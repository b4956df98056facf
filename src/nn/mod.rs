//! Small networks on ndarray with explicit forward caches and hand-written backward.
//!
//! Every network keeps its parameters in one flat `Vec<f32>`; layers are views into
//! it at fixed offsets. Gradients have the same flat layout, so optimizers, gradient
//! clipping, target updates and saving are operations on plain slices.
//!
//! The one network shape the suite needs, [`Net`], has two inputs:
//! `h0 = relu(enc(obs) + W_m msg + b0)`, then a trunk of linear layers with ReLU
//! between them. The observation encoder is a row gather for one-hot inputs
//! (a 256-way one-hot costs a copy of one row, not a 256-wide product) or a dense
//! linear layer for vector observations. The C-Net is a `Net` without message
//! input; the A-Net has one.

use ndarray::{Array1, Array2, ArrayView2, ArrayViewMut2};
use ndarray_rand::rand_distr::Uniform;
use ndarray_rand::RandomExt;
use serde::{Deserialize, Serialize};

use crate::error::{DiscoError, Result};
use crate::rng::Rng;

pub mod gemm;
pub mod recurrent;

use gemm::{matmul, Init};

/// A linear layer `y = x W (+ b)` stored at offsets in a flat parameter vector.
/// W is `n_in x n_out`, row-major.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Linear {
    /// Input width.
    pub n_in: usize,
    /// Output width.
    pub n_out: usize,
    w: usize,
    b: Option<usize>,
}

/// Cache of a [`Linear`] forward: its input.
#[derive(Debug, Clone)]
pub struct LinearCache {
    /// The layer's input.
    pub x: Array2<f32>,
}

impl Linear {
    /// A layer whose parameters start at `*offset`; advances the offset past them.
    pub fn alloc(offset: &mut usize, n_in: usize, n_out: usize, bias: bool) -> Self {
        let w = *offset;
        *offset += n_in * n_out;
        let b = if bias {
            let b = *offset;
            *offset += n_out;
            Some(b)
        } else {
            None
        };
        Self { n_in, n_out, w, b }
    }

    fn w<'a>(&self, p: &'a [f32]) -> ArrayView2<'a, f32> {
        ArrayView2::from_shape((self.n_in, self.n_out), &p[self.w..self.w + self.n_in * self.n_out])
            .expect("layer shape fits its slice")
    }

    /// `y = x W + b` (or `y += x W` into an existing output when accumulating;
    /// a bias is then added after the product).
    pub fn forward_into(&self, p: &[f32], x: ArrayView2<f32>, y: &mut Array2<f32>, accumulate: bool) {
        if accumulate {
            matmul(x, self.w(p), &mut y.view_mut(), Init::Keep, false);
            if let Some(b) = self.b {
                add_rows(y, &p[b..b + self.n_out]);
            }
        } else {
            self.forward_act(p, x, y, false);
        }
    }

    /// `y = x W + b`, then a ReLU when `relu`, in one pass (the sum starts from the bias).
    pub fn forward_act(&self, p: &[f32], x: ArrayView2<f32>, y: &mut Array2<f32>, relu: bool) {
        let init = match self.b {
            Some(b) => Init::Bias(&p[b..b + self.n_out]),
            None => Init::Zero,
        };
        matmul(x, self.w(p), &mut y.view_mut(), init, relu);
    }

    /// Forward with its cache.
    pub fn forward(&self, p: &[f32], x: Array2<f32>) -> (Array2<f32>, LinearCache) {
        let mut y = Array2::zeros((x.nrows(), self.n_out));
        self.forward_into(p, x.view(), &mut y, false);
        (y, LinearCache { x })
    }

    /// Backward: adds dL/dW and dL/db to `g`; returns dL/dx when `want_dx`.
    pub fn backward(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        dy: ArrayView2<f32>,
        g: &mut [f32],
        want_dx: bool,
    ) -> Option<Array2<f32>> {
        let mut dx = want_dx.then(|| Array2::zeros((dy.nrows(), self.n_in)));
        self.backward_into(p, x, dy, g, dx.as_mut().map(|d| d.view_mut()));
        dx
    }

    /// [`Linear::backward`] writing dL/dx (when given a place for it) into `dx`.
    pub fn backward_into(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        dy: ArrayView2<f32>,
        g: &mut [f32],
        dx: Option<ArrayViewMut2<f32>>,
    ) {
        {
            let mut gw =
                ArrayViewMut2::from_shape((self.n_in, self.n_out), &mut g[self.w..self.w + self.n_in * self.n_out])
                    .expect("layer shape fits its slice");
            matmul(x.t(), dy, &mut gw, Init::Keep, false);
        }
        if let Some(b) = self.b {
            add_column_sums(&mut g[b..b + self.n_out], dy);
        }
        if let Some(mut dx) = dx {
            matmul(dy, self.w(p).t(), &mut dx, Init::Zero, false);
        }
    }

    /// Initialises W and b uniformly in +-1/sqrt(fan_in) (PyTorch's default).
    fn init(&self, p: &mut [f32], fan_in: usize, rng: &mut Rng) {
        let w = Array2::random_using((self.n_in, self.n_out), init_distribution(fan_in), rng);
        p[self.w..self.w + self.n_in * self.n_out].copy_from_slice(w.as_slice().expect("a fresh array is contiguous"));
        if let Some(b) = self.b {
            fill_uniform(&mut p[b..b + self.n_out], fan_in, rng);
        }
    }
}

/// U(-1/sqrt(fan_in), 1/sqrt(fan_in)), PyTorch's default initialisation of a linear layer.
fn init_distribution(fan_in: usize) -> Uniform<f32> {
    let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
    Uniform::new(-bound, bound).expect("a finite bound > 0 gives a valid range")
}

/// Fills `p` from [`init_distribution`] with `ndarray-rand`, in order.
fn fill_uniform(p: &mut [f32], fan_in: usize, rng: &mut Rng) {
    let v = Array1::random_using(p.len(), init_distribution(fan_in), rng);
    p.copy_from_slice(v.as_slice().expect("a fresh array is contiguous"));
}

/// A one-hot encoder: row `i` of an `n x dim` table (the product of a one-hot
/// vector with a weight matrix, computed as a gather).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Embedding {
    /// Number of categories.
    pub n: usize,
    /// Output width.
    pub dim: usize,
    w: usize,
}

impl Embedding {
    /// An embedding whose parameters start at `*offset`.
    pub fn alloc(offset: &mut usize, n: usize, dim: usize) -> Self {
        let w = *offset;
        *offset += n * dim;
        Self { n, dim, w }
    }

    /// Adds row `idx[r]` of the table to row r of `y`.
    pub fn forward_add(&self, p: &[f32], idx: &[usize], y: &mut Array2<f32>) {
        let dim = self.dim;
        let table = &p[self.w..self.w + self.n * dim];
        match y.as_slice_mut() {
            Some(out) => {
                for (out, &i) in out.chunks_exact_mut(dim).zip(idx) {
                    out.iter_mut()
                        .zip(&table[i * dim..(i + 1) * dim])
                        .for_each(|(o, &v)| *o += v);
                }
            }
            None => {
                for (mut out, &i) in y.rows_mut().into_iter().zip(idx) {
                    out.iter_mut()
                        .zip(&table[i * dim..(i + 1) * dim])
                        .for_each(|(o, &v)| *o += v);
                }
            }
        }
    }

    /// Scatter-adds dL/dy rows into the gradient of the gathered table rows.
    pub fn backward(&self, idx: &[usize], dy: ArrayView2<f32>, g: &mut [f32]) {
        let dim = self.dim;
        let table = &mut g[self.w..self.w + self.n * dim];
        let dy = dy.as_standard_layout();
        for (d, &i) in dy.as_slice().expect("standard layout").chunks_exact(dim).zip(idx) {
            table[i * dim..(i + 1) * dim]
                .iter_mut()
                .zip(d)
                .for_each(|(gv, &v)| *gv += v);
        }
    }

    fn init(&self, p: &mut [f32], fan_in: usize, rng: &mut Rng) {
        let w = Array2::random_using((self.n, self.dim), init_distribution(fan_in), rng);
        p[self.w..self.w + self.n * self.dim].copy_from_slice(w.as_slice().expect("a fresh array is contiguous"));
    }
}

/// What a network observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum InputSpec {
    /// A category in `0..n`, fed as a one-hot vector (computed as a row gather).
    OneHot(usize),
    /// A dense vector of this width.
    Dense(usize),
}

impl InputSpec {
    /// The input's width as a vector.
    pub fn width(self) -> usize {
        match self {
            InputSpec::OneHot(n) | InputSpec::Dense(n) => n,
        }
    }
}

/// A network's shape: `relu(enc(obs) + W_m msg + b0)` of width `hidden[0]`, then
/// linear layers through the rest of `hidden` (ReLU between) to `out`; or, with
/// `dueling > 0`, the last hidden layer (after its ReLU) feeds a dueling head
/// (Wang et al. 2016, RLlib's DQN): an advantage stream `relu(. W + b) -> out`
/// and a value stream `relu(. W + b) -> 1`, each with one hidden layer of width
/// `dueling`, combined as `Q = V + A - mean(A)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetSpec {
    /// The observation input.
    pub input: InputSpec,
    /// Width of the message input (0: none).
    pub msg_in: usize,
    /// Hidden widths, at least one.
    pub hidden: Vec<usize>,
    /// Output width.
    pub out: usize,
    /// Hidden width of each stream of a dueling head (0: a plain linear output layer).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub dueling: usize,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// The dueling head's four layers (see [`NetSpec`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
struct Dueling {
    adv_hidden: Linear,
    adv_out: Linear,
    val_hidden: Linear,
    val_out: Linear,
}

/// The dueling head's activations: each stream's hidden layer (after its ReLU).
#[derive(Debug, Clone)]
struct DuelingCache {
    adv: Array2<f32>,
    val: Array2<f32>,
}

impl Dueling {
    fn alloc(off: &mut usize, features: usize, width: usize, out: usize) -> Self {
        Self {
            adv_hidden: Linear::alloc(off, features, width, true),
            adv_out: Linear::alloc(off, width, out, true),
            val_hidden: Linear::alloc(off, features, width, true),
            val_out: Linear::alloc(off, width, 1, true),
        }
    }

    fn init(&self, p: &mut [f32], rng: &mut Rng) {
        for l in [self.adv_hidden, self.adv_out, self.val_hidden, self.val_out] {
            l.init(p, l.n_in, rng);
        }
    }

    fn stream(hidden: &Linear, out: &Linear, p: &[f32], x: ArrayView2<f32>) -> (Array2<f32>, Array2<f32>) {
        let mut h = Array2::zeros((x.nrows(), hidden.n_out));
        hidden.forward_act(p, x, &mut h, true);
        let mut y = Array2::zeros((x.nrows(), out.n_out));
        out.forward_into(p, h.view(), &mut y, false);
        (h, y)
    }

    /// Q = V + A - mean(A), row by row.
    fn forward(&self, p: &[f32], x: ArrayView2<f32>) -> (Array2<f32>, DuelingCache) {
        let (adv, mut q) = Self::stream(&self.adv_hidden, &self.adv_out, p, x);
        let (val, v) = Self::stream(&self.val_hidden, &self.val_out, p, x);
        for (mut row, vr) in q.rows_mut().into_iter().zip(v.rows()) {
            let mean = row.sum() / row.len() as f32;
            row.mapv_inplace(|a| vr[0] + a - mean);
        }
        (q, DuelingCache { adv, val })
    }

    /// From dL/dQ: dL/dA = dQ - mean(dQ) and dL/dV = sum(dQ) per row, then back
    /// through both streams; returns dL/dx, the sum of the two streams' parts.
    fn backward(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        cache: &DuelingCache,
        dq: ArrayView2<f32>,
        g: &mut [f32],
    ) -> Array2<f32> {
        let mut da = dq.to_owned();
        let mut dv = Array2::zeros((dq.nrows(), 1));
        for (mut row, mut dvr) in da.rows_mut().into_iter().zip(dv.rows_mut()) {
            let sum = row.sum();
            let mean = sum / row.len() as f32;
            row.mapv_inplace(|d| d - mean);
            dvr[0] = sum;
        }
        let mut dx = Array2::zeros((x.nrows(), x.ncols()));
        for (hidden, out, h, d) in [
            (&self.adv_hidden, &self.adv_out, &cache.adv, da),
            (&self.val_hidden, &self.val_out, &cache.val, dv),
        ] {
            let mut dh = out.backward(p, h.view(), d.view(), g, true).expect("asked for dx");
            relu_backward(&mut dh, h);
            dx += &hidden.backward(p, x, dh.view(), g, true).expect("asked for dx");
        }
        dx
    }
}

/// A batch of observations.
#[derive(Debug, Clone)]
pub enum Obs {
    /// One category per row.
    Index(Vec<usize>),
    /// One dense vector per row.
    Dense(Array2<f32>),
}

impl Default for Obs {
    fn default() -> Self {
        Obs::Index(Vec::new())
    }
}

impl Obs {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.as_ref().rows()
    }

    /// A borrowed view.
    pub fn as_ref(&self) -> ObsRef<'_> {
        match self {
            Obs::Index(v) => ObsRef::Index(v),
            Obs::Dense(a) => ObsRef::Dense(a.view()),
        }
    }

    /// Becomes a copy of `obs`, reusing this one's storage when the kind matches.
    fn copy_from(&mut self, obs: ObsRef) {
        match (self, obs) {
            (Obs::Index(v), ObsRef::Index(src)) => {
                v.clear();
                v.extend_from_slice(src);
            }
            (Obs::Dense(a), ObsRef::Dense(src)) => a.fit_copy(src),
            (me, ObsRef::Index(src)) => *me = Obs::Index(src.to_vec()),
            (me, ObsRef::Dense(src)) => *me = Obs::Dense(src.to_owned()),
        }
    }
}

/// A batch of observations, borrowed.
#[derive(Debug, Clone, Copy)]
pub enum ObsRef<'a> {
    /// One category per row.
    Index(&'a [usize]),
    /// One dense vector per row.
    Dense(ArrayView2<'a, f32>),
}

impl ObsRef<'_> {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        match self {
            ObsRef::Index(v) => v.len(),
            ObsRef::Dense(a) => a.nrows(),
        }
    }
}

/// An array resized (not cleared: its next writer overwrites every element; a
/// new one starts at zeros) to
/// `rows x cols` if it has another shape; returned for writing.
pub fn fit(a: &mut Array2<f32>, rows: usize, cols: usize) -> &mut Array2<f32> {
    if a.dim() != (rows, cols) {
        *a = Array2::zeros((rows, cols));
    }
    a
}

/// Copies a view into an owned array, reusing its storage.
trait FitCopy {
    fn fit_copy(&mut self, src: ArrayView2<f32>);
}

impl FitCopy for Array2<f32> {
    fn fit_copy(&mut self, src: ArrayView2<f32>) {
        fit(self, src.nrows(), src.ncols()).assign(&src);
    }
}

/// max(x, 0) in place, 0 for NaN (as the product kernels' fused ReLU).
fn relu_in_place(a: &mut Array2<f32>) {
    a.mapv_inplace(|v| if v > 0.0 { v } else { 0.0 });
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
enum Encoder {
    OneHot(Embedding),
    Dense(Linear),
}

/// The two-input network (see the module doc), parameters in one flat vector.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Net {
    spec: NetSpec,
    encoder: Encoder,
    msg: Option<Linear>,
    b0: usize,
    trunk: Vec<Linear>,
    #[serde(default)]
    dueling: Option<Dueling>,
    /// The parameters, flat.
    pub params: Vec<f32>,
}

/// Cache of a [`Net`] forward, and the backward's buffers. Kept by a trainer
/// between iterations, its arrays are reused whenever the batch keeps its size.
#[derive(Debug, Clone, Default)]
pub struct NetCache {
    obs: Obs,
    msg: Option<Array2<f32>>,
    /// Post-ReLU activations feeding each trunk layer (and, with a dueling
    /// head, the head's input last).
    acts: Vec<Array2<f32>>,
    head: Option<DuelingCache>,
    /// The output of the last forward.
    out: Array2<f32>,
    /// The backward's gradients at each trunk layer's input (pre-ReLU).
    d: Vec<Array2<f32>>,
    /// dL/dmsg of the last backward that asked for it.
    dmsg: Array2<f32>,
    /// The dueling head's gradient at its input (pre-ReLU), when it has one.
    head_d: Option<Array2<f32>>,
}

impl NetCache {
    /// The output of the last forward.
    pub fn output(&self) -> &Array2<f32> {
        &self.out
    }

    /// The first hidden layer's activations (rows x hidden\[0\]).
    pub fn first_hidden(&self) -> &Array2<f32> {
        &self.acts[0]
    }
}

impl Net {
    /// A network of the given shape, initialised from `rng`.
    pub fn new(spec: NetSpec, rng: &mut Rng) -> Result<Self> {
        if spec.hidden.is_empty() || spec.hidden.contains(&0) {
            return Err(DiscoError::invalid(
                "hidden",
                format!("{:?}", spec.hidden),
                "a network needs at least one hidden layer, each of width >= 1",
            ));
        }
        if spec.out == 0 || spec.input.width() == 0 {
            return Err(DiscoError::invalid(
                "network",
                format!("{spec:?}"),
                "input and output widths must be >= 1",
            ));
        }
        let h0 = spec.hidden[0];
        let mut off = 0;
        let encoder = match spec.input {
            InputSpec::OneHot(n) => Encoder::OneHot(Embedding::alloc(&mut off, n, h0)),
            InputSpec::Dense(n) => Encoder::Dense(Linear::alloc(&mut off, n, h0, false)),
        };
        let msg = (spec.msg_in > 0).then(|| Linear::alloc(&mut off, spec.msg_in, h0, false));
        let b0 = off;
        off += h0;
        let mut trunk = Vec::new();
        let mut widths = spec.hidden.clone();
        if spec.dueling == 0 {
            widths.push(spec.out);
        }
        for w in widths.windows(2) {
            trunk.push(Linear::alloc(&mut off, w[0], w[1], true));
        }
        let features = *spec.hidden.last().expect("checked: at least one hidden layer");
        let dueling = (spec.dueling > 0).then(|| Dueling::alloc(&mut off, features, spec.dueling, spec.out));
        let mut net = Self {
            spec,
            encoder,
            msg,
            b0,
            trunk,
            dueling,
            params: vec![0.0; off],
        };
        net.init(rng);
        Ok(net)
    }

    fn init(&mut self, rng: &mut Rng) {
        let fan0 = self.spec.input.width() + self.spec.msg_in;
        let p = &mut self.params;
        match &self.encoder {
            Encoder::OneHot(e) => e.init(p, fan0, rng),
            Encoder::Dense(l) => l.init(p, fan0, rng),
        }
        if let Some(m) = &self.msg {
            m.init(p, fan0, rng);
        }
        fill_uniform(&mut p[self.b0..self.b0 + self.spec.hidden[0]], fan0, rng);
        for l in &self.trunk {
            l.init(p, l.n_in, rng);
        }
        if let Some(d) = &self.dueling {
            d.init(p, rng);
        }
    }

    /// The network's shape.
    pub fn spec(&self) -> &NetSpec {
        &self.spec
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// A zero gradient of the right length.
    pub fn zero_grad(&self) -> Vec<f32> {
        vec![0.0; self.params.len()]
    }

    /// Forward pass; `msg` is required exactly when the spec has a message input.
    pub fn forward(&self, obs: Obs, msg: Option<Array2<f32>>) -> (Array2<f32>, NetCache) {
        let mut cache = NetCache::default();
        self.forward_in(obs.as_ref(), msg.as_ref().map(|m| m.view()), &mut cache);
        (cache.out.clone(), cache)
    }

    /// Forward pass into `cache`, whose buffers are reused from the last call
    /// (a trainer keeps one per network: no allocation once the batch size is
    /// fixed). Returns the output, which stays in the cache.
    pub fn forward_in<'c>(
        &self,
        obs: ObsRef,
        msg: Option<ArrayView2<f32>>,
        cache: &'c mut NetCache,
    ) -> &'c Array2<f32> {
        let rows = obs.rows();
        let h0 = self.spec.hidden[0];
        cache.obs.copy_from(obs);
        match msg {
            Some(m) => cache.msg.get_or_insert_with(|| Array2::zeros((0, 0))).fit_copy(m),
            None => cache.msg = None,
        }
        let layers = self.trunk.len() + usize::from(self.dueling.is_some());
        cache.acts.resize_with(layers, || Array2::zeros((0, 0)));
        let z = fit(&mut cache.acts[0], rows, h0);
        self.first_layer_into(&cache.obs, cache.msg.as_ref(), z, true);
        self.trunk_in(cache);
        &cache.out
    }

    /// z = b0 + enc(obs) + msg W_m into `z` (rows x the first hidden width),
    /// then the ReLU when `relu` (fused into the last product).
    fn first_layer_into(&self, obs: &Obs, msg: Option<&Array2<f32>>, z: &mut Array2<f32>, relu: bool) {
        let h0 = self.spec.hidden[0];
        let p = &self.params;
        let b0 = &p[self.b0..self.b0 + h0];
        let has_msg = self.msg.is_some();
        match (&self.encoder, obs) {
            (Encoder::OneHot(e), Obs::Index(idx)) => {
                for mut r in z.rows_mut() {
                    r.as_slice_mut().expect("row-major").copy_from_slice(b0);
                }
                e.forward_add(p, idx, z);
                if !has_msg && relu {
                    relu_in_place(z);
                }
            }
            (Encoder::Dense(l), Obs::Dense(x)) => {
                matmul(x.view(), l.w(p), &mut z.view_mut(), Init::Bias(b0), !has_msg && relu)
            }
            _ => panic!("observation kind does not match the network's input spec"),
        }
        match (&self.msg, msg) {
            (Some(l), Some(m)) => matmul(m.view(), l.w(p), &mut z.view_mut(), Init::Keep, relu),
            (None, None) => {}
            _ => panic!("message input given to a network without one, or missing"),
        }
    }

    /// The trunk and head from `cache.acts[0]` (the first hidden layer's
    /// activations) to `cache.out`. Without a dueling head the trunk's last
    /// layer is the output (no ReLU).
    fn trunk_in(&self, cache: &mut NetCache) {
        let p = &self.params;
        let rows = cache.acts[0].nrows();
        for (i, l) in self.trunk.iter().enumerate() {
            let (below, above) = cache.acts.split_at_mut(i + 1);
            let x = below[i].view();
            match above.first_mut() {
                Some(y) => l.forward_act(p, x, fit(y, rows, l.n_out), true),
                None => l.forward_act(p, x, fit(&mut cache.out, rows, l.n_out), false),
            }
        }
        cache.head = None;
        if let Some(d) = &self.dueling {
            let (q, c) = d.forward(p, cache.acts.last().expect("at least one activation").view());
            cache.out = q;
            cache.head = Some(c);
        }
    }

    /// The first hidden layer's pre-activations (before its ReLU) of `obs`
    /// hearing `msg`: b0 + enc(obs) + msg W_m. With
    /// [`Net::message_weights`] and [`Net::forward_from_first`], a message's
    /// many values can be scored from one such row (the first layer is
    /// linear in the message).
    pub fn first_preactivation(&self, obs: Obs, msg: Option<Array2<f32>>) -> Array2<f32> {
        let mut z = Array2::zeros((obs.rows(), self.spec.hidden[0]));
        self.first_layer_into(&obs, msg.as_ref(), &mut z, false);
        z
    }

    /// The message input's weights W_m (message width x the first hidden
    /// width), when the network hears a message.
    pub fn message_weights(&self) -> Option<ArrayView2<'_, f32>> {
        self.msg.as_ref().map(|l| l.w(&self.params))
    }

    /// The output from the first hidden layer's pre-activations `z`: its
    /// ReLU, the trunk and the head, as [`Net::forward`] continues.
    pub fn forward_from_first(&self, z: Array2<f32>) -> Array2<f32> {
        self.cache_from_first(z).out
    }

    /// The forward from the first pre-activations `z` (their ReLU, the
    /// trunk, the head), its activations kept for a backward.
    fn cache_from_first(&self, mut z: Array2<f32>) -> NetCache {
        relu_in_place(&mut z);
        let layers = self.trunk.len() + usize::from(self.dueling.is_some());
        let mut cache = NetCache {
            acts: vec![z],
            ..NetCache::default()
        };
        cache.acts.resize_with(layers, || Array2::zeros((0, 0)));
        self.trunk_in(&mut cache);
        cache
    }

    /// Forward without keeping a cache (evaluation).
    pub fn predict(&self, obs: Obs, msg: Option<Array2<f32>>) -> Array2<f32> {
        self.forward(obs, msg).0
    }

    /// Backward from dL/dout: adds parameter gradients into `g`; returns dL/dmsg
    /// when the network has a message input and `want_dmsg`.
    pub fn backward(
        &self,
        cache: &NetCache,
        dout: ArrayView2<f32>,
        g: &mut [f32],
        want_dmsg: bool,
    ) -> Option<Array2<f32>> {
        let mut cache = cache.clone();
        self.backward_in(&mut cache, dout, g, want_dmsg).cloned()
    }

    /// [`Net::backward`] with the layers' gradients in the cache's reused
    /// buffers; dL/dmsg (when asked) stays there too.
    pub fn backward_in<'c>(
        &self,
        cache: &'c mut NetCache,
        dout: ArrayView2<f32>,
        g: &mut [f32],
        want_dmsg: bool,
    ) -> Option<&'c Array2<f32>> {
        self.trunk_backward_in(cache, dout, g);
        let p = &self.params;
        let rows = dout.nrows();
        // A dueling head right on the first hidden layer leaves no trunk: its gradient is d0.
        let d = cache.d.first().map_or(dout, |d| d.view());
        let d = if self.trunk.is_empty() {
            cache.head_d.as_ref().map_or(d, |h| h.view())
        } else {
            d
        };
        let h0 = self.spec.hidden[0];
        add_column_sums(&mut g[self.b0..self.b0 + h0], d);
        match (&self.encoder, &cache.obs) {
            (Encoder::OneHot(e), Obs::Index(idx)) => e.backward(idx, d, g),
            (Encoder::Dense(l), Obs::Dense(x)) => l.backward_into(p, x.view(), d, g, None),
            _ => unreachable!("checked in forward"),
        }
        match (&self.msg, &cache.msg) {
            (Some(l), Some(m)) => {
                let dm = want_dmsg.then(|| fit(&mut cache.dmsg, rows, l.n_in).view_mut());
                let wanted = dm.is_some();
                l.backward_into(p, m.view(), d, g, dm);
                wanted.then_some(&cache.dmsg)
            }
            _ => None,
        }
    }

    /// The head's and the trunk's backward from dL/dout: their parameter
    /// gradients into `g`, dL/d(pre-activation of each trunk input) into
    /// `cache.d` (and the head's input gradient into `cache.head_d`).
    fn trunk_backward_in(&self, cache: &mut NetCache, dout: ArrayView2<f32>, g: &mut [f32]) {
        let p = &self.params;
        let rows = dout.nrows();
        cache.head_d = match (&self.dueling, &cache.head) {
            (Some(head), Some(hc)) => {
                let features = cache.acts.last().expect("at least one activation");
                let mut d = head.backward(p, features.view(), hc, dout, g);
                relu_backward(&mut d, features);
                Some(d)
            }
            _ => None,
        };
        let top = cache.head_d.as_ref().map_or(dout, |d| d.view());
        // d[i]: dL/d(pre-activation of acts[i]), from trunk layer i's backward and acts[i]'s ReLU.
        cache.d.resize_with(self.trunk.len(), || Array2::zeros((0, 0)));
        for (i, l) in self.trunk.iter().enumerate().rev() {
            let (below, above) = cache.d.split_at_mut(i + 1);
            let dy = above.first().map_or(top, |d| d.view());
            let x = &cache.acts[i];
            let dx = fit(&mut below[i], rows, l.n_in);
            l.backward_into(p, x.view(), dy, g, Some(dx.view_mut()));
            relu_backward(dx, x);
        }
    }

    /// dL/dz at the first hidden layer's pre-activations `z`: the forward
    /// from `z` ([`Net::forward_from_first`]), `dout_of` its output's dL/dout,
    /// and back (its adjoint). With [`Net::message_weights`], a message's
    /// gradient without the first layer's products. The trunk's parameter
    /// gradients are thrown away.
    pub fn backward_to_first(&self, z: Array2<f32>, dout_of: impl FnOnce(&Array2<f32>) -> Array2<f32>) -> Array2<f32> {
        let mut cache = self.cache_from_first(z);
        let dout = dout_of(&cache.out);
        let mut scratch = self.zero_grad();
        self.trunk_backward_in(&mut cache, dout.view(), &mut scratch);
        // A dueling head right on the first hidden layer leaves no trunk: its gradient is dL/dz.
        match cache.d.first_mut() {
            Some(d) => std::mem::take(d),
            None => cache
                .head_d
                .take()
                .expect("a network without a trunk has a dueling head"),
        }
    }

    /// theta_target <- tau * theta + (1 - tau) * theta_target (paper Eq. 3), on `self`
    /// as the target.
    pub fn soft_update_from(&mut self, online: &Net, tau: f32) {
        soft_update(&mut self.params, &online.params, tau);
    }
}

/// A network as saved to disk: its shape and its flat parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedNet {
    /// The shape.
    pub spec: NetSpec,
    /// The parameters, in the layout [`Net::new`] gives the shape.
    pub params: Vec<f32>,
}

impl Net {
    /// The network's saved form.
    pub fn to_saved(&self) -> SavedNet {
        SavedNet {
            spec: self.spec.clone(),
            params: self.params.clone(),
        }
    }

    /// Rebuilds a network from its saved form, checking that the parameters fit the shape.
    pub fn from_saved(saved: SavedNet) -> Result<Self> {
        let mut net = Net::new(saved.spec, &mut crate::rng::rng_from_seed(0))?;
        if saved.params.len() != net.params.len() {
            return Err(DiscoError::invalid(
                "params",
                saved.params.len(),
                format!("the network's shape needs {} parameters", net.params.len()),
            ));
        }
        if let Some(bad) = saved.params.iter().find(|v| !v.is_finite()) {
            return Err(DiscoError::invalid("params", bad, "parameters must be finite"));
        }
        net.params = saved.params;
        Ok(net)
    }
}

/// Adds `bias` to every row of `y`.
pub(crate) fn add_rows(y: &mut Array2<f32>, bias: &[f32]) {
    for mut row in y.rows_mut() {
        row.iter_mut().zip(bias).for_each(|(v, &b)| *v += b);
    }
}

/// Adds the column sums of `d` into `g` (a bias's gradient), row by row.
pub(crate) fn add_column_sums(g: &mut [f32], d: ArrayView2<f32>) {
    match d.as_slice() {
        Some(all) if d.ncols() == g.len() && !g.is_empty() => dispatch_simd(|| {
            // Blocks of 32 columns (4 AVX2 registers), then of 8, then single
            // columns stay in registers for the whole pass over the rows,
            // instead of a load and a store of `g` per row; each column is
            // still g + row 0 + row 1 + ... in row order.
            let c0 = column_block_sums::<COLUMN_BLOCK>(g, all, 0);
            let c0 = column_block_sums::<8>(g, all, c0);
            column_block_sums::<1>(g, all, c0);
        }),
        _ => {
            for row in d.rows() {
                g.iter_mut().zip(row.iter()).for_each(|(gv, &v)| *gv += v);
            }
        }
    }
}

/// Columns per register block of [`add_column_sums`].
const COLUMN_BLOCK: usize = 32;

/// From column `c0` on, while W columns remain: `g[j] += sum over rows r of
/// all[r * n + j]` (n = g.len()) for the block's W columns, in row order, the W
/// partial sums held in registers. Returns the first column not summed.
#[inline(always)]
fn column_block_sums<const W: usize>(g: &mut [f32], all: &[f32], mut c0: usize) -> usize {
    let n = g.len();
    while c0 + W <= n {
        let mut acc = [0.0f32; W];
        acc.copy_from_slice(&g[c0..c0 + W]);
        for row in all.chunks_exact(n) {
            let block: &[f32; W] = row[c0..c0 + W].try_into().expect("W columns");
            for (a, &v) in acc.iter_mut().zip(block) {
                *a += v;
            }
        }
        g[c0..c0 + W].copy_from_slice(&acc);
        c0 += W;
    }
    c0
}

/// dL/dz = dL/dx where the ReLU's output x is positive, 0 elsewhere (in place).
fn relu_backward(d: &mut Array2<f32>, x: &Array2<f32>) {
    match (d.as_slice_mut(), x.as_slice()) {
        (Some(d), Some(x)) => relu_mask(d, x),
        _ => ndarray::Zip::from(d).and(x).for_each(|dv, &xv| {
            *dv = if xv > 0.0 { *dv } else { 0.0 };
        }),
    }
}

/// `d[i] = if x[i] > 0 { d[i] } else { +0.0 }` over two slices of one length.
/// With AVX2 every vector of `d` is loaded, and-ed with the comparison's mask
/// and stored whole: left to itself LLVM turns the select into a masked store
/// of zeros, which AMD's cores run microcoded (8% of a Complex Matrix step on
/// an EPYC). Both paths give the same bits.
fn relu_mask(d: &mut [f32], x: &[f32]) {
    assert_eq!(d.len(), x.len(), "a gradient and its activations");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(d: &mut [f32], x: &[f32]) {
            use std::arch::x86_64::*;
            let zero = _mm256_setzero_ps();
            let (dv, d_rest) = d.as_chunks_mut::<8>();
            let (xv, x_rest) = x.as_chunks::<8>();
            for (dc, xc) in dv.iter_mut().zip(xv) {
                // SAFETY: each chunk is 8 in-bounds f32s; unaligned loads and stores.
                unsafe {
                    let keep = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_loadu_ps(xc.as_ptr()), zero);
                    let v = _mm256_and_ps(_mm256_loadu_ps(dc.as_ptr()), keep);
                    _mm256_storeu_ps(dc.as_mut_ptr(), v);
                }
            }
            for (dv, &xv) in d_rest.iter_mut().zip(x_rest) {
                *dv = if xv > 0.0 { *dv } else { 0.0 };
            }
        }
        // SAFETY: AVX2 was detected on this CPU just above.
        unsafe { avx2(d, x) };
        return;
    }
    for (dv, &xv) in d.iter_mut().zip(x) {
        *dv = if xv > 0.0 { *dv } else { 0.0 };
    }
}

/// theta_target <- tau theta + (1 - tau) theta_target, element by element.
pub fn soft_update(target: &mut [f32], online: &[f32], tau: f32) {
    for (t, &o) in target.iter_mut().zip(online) {
        *t = tau * o + (1.0 - tau) * *t;
    }
}

/// Lanes of [`sum_of_squares`]: four AVX-512 registers of partial sums (one would wait on its own additions).
const SUM_LANES: usize = 64;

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
struct LaneSquares<'a> {
    acc: &'a mut [f32; SUM_LANES],
    chunks: &'a [[f32; SUM_LANES]],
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ClipMode {
    /// Scale the whole gradient to a global L2 norm of at most the limit.
    Norm,
    /// Clamp every component to [-limit, limit] (DIAL's code).
    Value,
}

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum OptimizerKind {
    /// Adam (beta1 0.9, beta2 0.999, eps 1e-8).
    Adam,
    /// RMSprop (alpha 0.99, eps 1e-8), DIAL's optimizer.
    Rmsprop,
    /// Plain stochastic gradient descent (no momentum).
    Sgd,
}

/// An optimizer's state for one flat parameter vector.
#[derive(Debug, Clone)]
pub enum Optimizer {
    /// Adam with bias correction.
    Adam {
        /// Learning rate.
        lr: f32,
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
    /// Plain SGD: params -= lr * g.
    Sgd {
        /// Learning rate.
        lr: f32,
    },
}

impl Optimizer {
    /// A fresh optimizer for `n` parameters.
    pub fn new(kind: OptimizerKind, lr: f32, n: usize) -> Self {
        match kind {
            OptimizerKind::Adam => Optimizer::Adam {
                lr,
                m: vec![0.0; n],
                v: vec![0.0; n],
                t: 0,
            },
            OptimizerKind::Rmsprop => Optimizer::Rmsprop { lr, v: vec![0.0; n] },
            OptimizerKind::Sgd => Optimizer::Sgd { lr },
        }
    }

    /// One step: params -= update(g).
    pub fn step(&mut self, params: &mut [f32], g: &[f32]) {
        match self {
            Optimizer::Adam { lr, m, v, t } => {
                const B1: f32 = 0.9;
                const B2: f32 = 0.999;
                *t += 1;
                let k = AdamStep {
                    b1: B1,
                    b2: B2,
                    step: *lr / (1.0 - B1.powi(*t)),
                    inv_c2s: 1.0 / (1.0 - B2.powi(*t)).sqrt(),
                };
                dispatch_simd(AdamKernel { k: &k, params, g, m, v });
            }
            Optimizer::Rmsprop { lr, v } => {
                let lr = *lr;
                dispatch_simd(RmspropKernel { lr, params, g, v });
            }
            Optimizer::Sgd { lr } => {
                let lr = *lr;
                dispatch_simd(|| params.iter_mut().zip(g).for_each(|(p, &gi)| *p -= lr * gi));
            }
        }
    }
}

/// Adam's per-step constants.
struct AdamStep {
    b1: f32,
    b2: f32,
    /// lr / (1 - b1^t)
    step: f32,
    /// 1 / sqrt(1 - b2^t)
    inv_c2s: f32,
}

const OPT_EPS: f32 = 1e-8;

/// Moments below this are set to 0: moments of parameters whose gradient is 0
/// (embedding rows of numbers not in the batch) decay geometrically into
/// subnormal floats, which cost the CPU ~100x per operation. At this size they
/// move no parameter by more than 1e-22 x lr.
const FLUSH: f32 = 1e-30;

#[inline(always)]
fn flush(v: f32) -> f32 {
    if v.abs() < FLUSH {
        0.0
    } else {
        v
    }
}

/// One Adam step over a flat vector (a [`SimdKernel`]).
struct AdamKernel<'a> {
    k: &'a AdamStep,
    params: &'a mut [f32],
    g: &'a [f32],
    m: &'a mut [f32],
    v: &'a mut [f32],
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
            *mi = flush(k.b1 * *mi + (1.0 - k.b1) * gi);
            *vi = flush(k.b2 * *vi + (1.0 - k.b2) * gi * gi);
            *p -= k.step * *mi / (vi.sqrt() * k.inv_c2s + OPT_EPS);
        }
    }
}

/// One RMSprop step over a flat vector (a [`SimdKernel`]).
struct RmspropKernel<'a> {
    lr: f32,
    params: &'a mut [f32],
    g: &'a [f32],
    v: &'a mut [f32],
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

/// An element-wise loop that [`dispatch_simd`] compiles once per instruction
/// set. A closure is one; a large loop is better a struct whose `run` is
/// `#[inline(always)]`: a closure's body is a function of its own, which the
/// compiler may keep out of line (and so compiled for SSE2 only) when it is
/// large and called from every path.
pub(crate) trait SimdKernel: Sized {
    /// The loop.
    fn run(self);
}

impl<F: FnOnce()> SimdKernel for F {
    #[inline(always)]
    fn run(self) {
        self()
    }
}

/// Runs an element-wise kernel compiled for AVX-512 or AVX2 when the CPU has
/// it (the same arithmetic, 16 or 8 lanes wide instead of SSE2's 4), else the
/// portable build. FMA is deliberately not enabled: Rust never contracts `a * b
/// + c` into a fused multiply-add by itself, so it would buy nothing here, and
/// a fused operation rounds once where the portable path rounds twice. Every
/// lane does the same IEEE operations in the same order, so results do not
/// depend on which path ran (tested: `simd_and_portable_kernels_agree_bit_for_bit`).
#[inline(always)]
pub(crate) fn dispatch_simd(kernel: impl SimdKernel) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        unsafe fn avx512(kernel: impl SimdKernel) {
            kernel.run()
        }
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(kernel: impl SimdKernel) {
            kernel.run()
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature was detected on this CPU just above.
            unsafe { avx512(kernel) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            unsafe { avx2(kernel) };
            return;
        }
    }
    kernel.run()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_from_seed;
    use rand::Rng as _;

    /// The parameter count a spec needs, from its shape alone: the encoder
    /// (a table or a matrix of input x hidden[0]), the message matrix, the
    /// first bias, then each trunk layer's weight and bias.
    fn params_of(spec: &NetSpec) -> usize {
        let h0 = spec.hidden[0];
        let mut widths = spec.hidden.clone();
        let d = spec.dueling;
        let head = if d == 0 {
            widths.push(spec.out);
            0
        } else {
            let f = *spec.hidden.last().unwrap();
            (f * d + d) + (d * spec.out + spec.out) + (f * d + d) + (d + 1)
        };
        spec.input.width() * h0
            + spec.msg_in * h0
            + h0
            + widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<usize>()
            + head
    }

    /// The initialisation (ndarray-rand) draws U(-b, b), b = 1/sqrt(fan_in),
    /// and repeats from its seed. For the 256 x 64 embedding of the Complex
    /// Matrix C-Net (fan_in 256, n = 16384): the sample mean has sd
    /// b/sqrt(3n) and the mean square has mean b^2/3 and sd b^2 sqrt(4/(45n));
    /// we allow 5 sd.
    #[test]
    fn initialisation_is_uniform_in_the_fan_in_bound_and_repeats() {
        let spec = NetSpec {
            input: InputSpec::OneHot(256),
            msg_in: 0,
            hidden: vec![64],
            out: 8,
            dueling: 0,
        };
        let a = Net::new(spec.clone(), &mut rng_from_seed(3)).unwrap();
        let b = Net::new(spec.clone(), &mut rng_from_seed(3)).unwrap();
        let c = Net::new(spec, &mut rng_from_seed(4)).unwrap();
        assert_eq!(a.params, b.params);
        assert_ne!(a.params, c.params);
        let table = &a.params[..256 * 64];
        let bound = 1.0 / 256f64.sqrt();
        assert!(table.iter().all(|&v| f64::from(v).abs() < bound));
        let n = table.len() as f64;
        let mean = table.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let msq = table.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 5.0 * bound / (3.0 * n).sqrt(), "mean {mean}");
        let want = bound * bound / 3.0;
        assert!(
            (msq - want).abs() < 5.0 * bound * bound * (4.0 / (45.0 * n)).sqrt(),
            "mean square {msq} vs {want}"
        );
    }

    /// The AVX2 build of each element-wise kernel (taken when this CPU has
    /// AVX2) and the portable build give the same bits, on values that cross
    /// the flush threshold, zeros and large magnitudes.
    #[test]
    fn simd_and_portable_kernels_agree_bit_for_bit() {
        let mut rng = rng_from_seed(17);
        let n = 1027;
        let mut draw = |scale: f32| -> Vec<f32> {
            (0..n)
                .map(|i| match i % 7 {
                    0 => 0.0,
                    1 => rng.random_range(-1e-29f32..1e-29),
                    _ => rng.random_range(-scale..scale),
                })
                .collect()
        };
        let (p0, g, m0, v0) = (
            draw(3.0),
            draw(50.0),
            draw(1.0),
            draw(1.0).iter().map(|x| x.abs()).collect::<Vec<_>>(),
        );
        let k = AdamStep {
            b1: 0.9,
            b2: 0.999,
            step: 1e-3 / (1.0 - 0.9f32.powi(3)),
            inv_c2s: 1.0 / (1.0 - 0.999f32.powi(3)).sqrt(),
        };
        let (mut pa, mut ma, mut va) = (p0.clone(), m0.clone(), v0.clone());
        AdamKernel {
            k: &k,
            params: &mut pa,
            g: &g,
            m: &mut ma,
            v: &mut va,
        }
        .run();
        let (mut pb, mut mb, mut vb) = (p0.clone(), m0.clone(), v0.clone());
        dispatch_simd(AdamKernel {
            k: &k,
            params: &mut pb,
            g: &g,
            m: &mut mb,
            v: &mut vb,
        });
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!((bits(&pa), bits(&ma), bits(&va)), (bits(&pb), bits(&mb), bits(&vb)));
        assert_ne!(bits(&pa), bits(&p0), "the kernel moved the parameters");
        let (mut pa, mut va) = (p0.clone(), v0.clone());
        RmspropKernel {
            lr: 1e-3,
            params: &mut pa,
            g: &g,
            v: &mut va,
        }
        .run();
        let (mut pb, mut vb) = (p0.clone(), v0.clone());
        dispatch_simd(RmspropKernel {
            lr: 1e-3,
            params: &mut pb,
            g: &g,
            v: &mut vb,
        });
        assert_eq!((bits(&pa), bits(&va)), (bits(&pb), bits(&vb)));
        let x = Array2::from_shape_vec((n, 1), p0.clone()).unwrap();
        let mut da = Array2::from_shape_vec((n, 1), g.clone()).unwrap();
        let mut db = da.clone();
        for (d, &xv) in da.iter_mut().zip(x.iter()) {
            *d = if xv > 0.0 { *d } else { 0.0 };
        }
        relu_backward(&mut db, &x);
        assert_eq!(bits(da.as_slice().unwrap()), bits(db.as_slice().unwrap()));
    }

    /// The register-blocked column sums give, bit for bit, each column's sum
    /// g + row 0 + row 1 + ... in row order, on widths around the 8- and
    /// 32-column blocks, and on a strided (transposed) view.
    #[test]
    fn column_sums_are_row_order_sums_bit_for_bit() {
        let mut rng = rng_from_seed(17);
        for (rows, cols) in [
            (1, 1),
            (3, 7),
            (160, 8),
            (5, 31),
            (160, 32),
            (9, 33),
            (160, 64),
            (7, 70),
            (96, 384),
        ] {
            let d = Array2::from_shape_fn((rows, cols), |_| {
                rng.random_range(-3.0f32..3.0) * 10f32.powi(rng.random_range(-4..4))
            });
            let g0: Vec<f32> = (0..cols).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let want: Vec<u32> = (0..cols)
                .map(|j| (0..rows).fold(g0[j], |acc, r| acc + d[[r, j]]).to_bits())
                .collect();
            let dt = d.t().to_owned();
            for (view, layout) in [(d.view(), "contiguous"), (dt.t(), "strided")] {
                let mut g = g0.clone();
                add_column_sums(&mut g, view);
                let got: Vec<u32> = g.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, want, "{rows} x {cols} {layout}");
            }
        }
    }

    /// The ReLU's backward mask keeps d where x > 0 and writes +0.0 elsewhere,
    /// for x = -0, +0, NaN, +-inf and negative d, on every length around the
    /// 8-lane vectors (the tail is scalar), bit for bit against the select.
    #[test]
    fn relu_mask_is_the_select_bit_for_bit() {
        let xs = [
            1.5,
            -0.0,
            0.0,
            f32::NAN,
            -2.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e-40,
            -1e-40,
            3.0,
        ];
        let ds = [-1.0, 2.0, -0.0, f32::NAN, 4.0, -5.0, 6.0, -7.0, 8.0, -9.0, 1e-39];
        for n in [0, 1, 7, 8, 9, 16, 23, 41] {
            let x: Vec<f32> = (0..n).map(|i| xs[i % xs.len()]).collect();
            let d0: Vec<f32> = (0..n).map(|i| ds[(i * 3) % ds.len()]).collect();
            let want: Vec<u32> = d0
                .iter()
                .zip(&x)
                .map(|(&d, &x)| if x > 0.0 { d } else { 0.0 }.to_bits())
                .collect();
            let mut d = d0.clone();
            relu_mask(&mut d, &x);
            assert_eq!(d.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want, "length {n}");
        }
    }

    /// A scalar loss of the network output with a known gradient: L = sum(out * c).
    fn loss_and_grad(net: &Net, obs: &Obs, msg: &Option<Array2<f32>>, c: &Array2<f32>) -> f64 {
        let out = net.predict(obs.clone(), msg.clone());
        out.iter()
            .zip(c.iter())
            .map(|(&o, &ci)| f64::from(o) * f64::from(ci))
            .sum()
    }

    // Parameters are perturbed in place by index.
    #[allow(clippy::needless_range_loop)]
    fn check_net(spec: NetSpec, obs: Obs, msg: Option<Array2<f32>>) {
        let mut rng = rng_from_seed(1);
        let mut net = Net::new(spec.clone(), &mut rng).unwrap();
        let rows = obs.rows();
        let c = Array2::from_shape_fn((rows, spec.out), |(i, j)| ((i * 7 + j * 3) % 5) as f32 * 0.3 - 0.6);
        let (_, cache) = net.forward(obs.clone(), msg.clone());
        let mut g = net.zero_grad();
        let dmsg = net.backward(&cache, c.view(), &mut g, true);
        // Which ReLUs are on: a perturbation that switches one crosses a kink, where a
        // finite difference is not a derivative; such parameters are skipped (and counted).
        let pattern = |net: &Net| -> Vec<bool> {
            let (_, cache) = net.forward(obs.clone(), msg.clone());
            let head = cache.head.iter().flat_map(|h| [&h.adv, &h.val]);
            cache
                .acts
                .iter()
                .chain(head)
                .flat_map(|a| a.iter().map(|&v| v > 0.0).collect::<Vec<_>>())
                .collect()
        };
        let base = pattern(&net);
        let h = 2e-3f32;
        let (mut checked, mut skipped) = (0, 0);
        for i in 0..net.n_params() {
            let orig = net.params[i];
            net.params[i] = orig + h;
            let lp = loss_and_grad(&net, &obs, &msg, &c);
            let kink = pattern(&net) != base;
            net.params[i] = orig - h;
            let lm = loss_and_grad(&net, &obs, &msg, &c);
            let kink = kink || pattern(&net) != base;
            net.params[i] = orig;
            if kink {
                skipped += 1;
                continue;
            }
            let fd = (lp - lm) / (2.0 * f64::from(h));
            let an = f64::from(g[i]);
            assert!(
                (fd - an).abs() < 2e-3 * (1.0 + fd.abs()),
                "param {i}: analytic {an} vs fd {fd}"
            );
            checked += 1;
        }
        assert!(
            skipped * 10 <= net.n_params(),
            "{skipped} of {} parameters sit on a kink",
            net.n_params()
        );
        assert!(checked > 0);
        assert_eq!(net.n_params(), params_of(&spec), "{spec:?}");
        if let Some(m) = msg {
            let dmsg = dmsg.expect("message gradient");
            let mut mm = m.clone();
            for r in 0..m.nrows() {
                for cidx in 0..m.ncols() {
                    let orig = mm[[r, cidx]];
                    mm[[r, cidx]] = orig + h;
                    let lp = loss_and_grad(&net, &obs, &Some(mm.clone()), &c);
                    mm[[r, cidx]] = orig - h;
                    let lm = loss_and_grad(&net, &obs, &Some(mm.clone()), &c);
                    mm[[r, cidx]] = orig;
                    let fd = (lp - lm) / (2.0 * f64::from(h));
                    let an = f64::from(dmsg[[r, cidx]]);
                    assert!(
                        (fd - an).abs() < 2e-3 * (1.0 + fd.abs()),
                        "msg ({r},{cidx}): {an} vs {fd}"
                    );
                }
            }
        }
    }

    /// A cache reused across batches of other sizes and contents gives the
    /// bits a fresh cache gives (outputs, parameter gradients, dL/dmsg): no
    /// stale buffer leaks into a pass. Plain, dueling and dense networks.
    #[test]
    fn reused_caches_give_the_bits_of_fresh_ones() {
        let specs = [
            (InputSpec::OneHot(6), 4, vec![5, 4], 0),
            (InputSpec::OneHot(6), 3, vec![5], 7),
            (InputSpec::Dense(3), 0, vec![6, 6], 0),
        ];
        for (input, msg_in, hidden, dueling) in specs {
            let spec = NetSpec {
                input,
                msg_in,
                hidden,
                out: 3,
                dueling,
            };
            let net = Net::new(spec.clone(), &mut rng_from_seed(2)).unwrap();
            let batch = |rows: usize, salt: usize| {
                let obs = match input {
                    InputSpec::OneHot(n) => Obs::Index((0..rows).map(|r| (r * 5 + salt) % n).collect()),
                    InputSpec::Dense(w) => Obs::Dense(Array2::from_shape_fn((rows, w), |(i, j)| {
                        ((i + j + salt) % 4) as f32 - 1.5
                    })),
                };
                let msg = (msg_in > 0)
                    .then(|| Array2::from_shape_fn((rows, msg_in), |(i, j)| ((i * j + salt) % 3) as f32 * 0.4));
                let dout = Array2::from_shape_fn((rows, 3), |(i, j)| ((i + 2 * j + salt) % 5) as f32 * 0.2 - 0.4);
                (obs, msg, dout)
            };
            let pass = |cache: &mut NetCache, (obs, msg, dout): &(Obs, Option<Array2<f32>>, Array2<f32>)| {
                let out = net
                    .forward_in(obs.as_ref(), msg.as_ref().map(|m| m.view()), cache)
                    .clone();
                let mut g = net.zero_grad();
                let dmsg = net.backward_in(cache, dout.view(), &mut g, true).cloned();
                (out, g, dmsg)
            };
            let (a, b) = (batch(7, 0), batch(4, 1));
            let fresh = pass(&mut NetCache::default(), &a);
            let mut reused = NetCache::default();
            pass(&mut reused, &b);
            pass(&mut reused, &a);
            assert_eq!(pass(&mut reused, &a), fresh, "{spec:?}");
            assert_ne!(pass(&mut reused, &b).0, fresh.0);
        }
    }

    #[test]
    fn two_input_net_with_one_hot_observations_matches_finite_differences() {
        let spec = NetSpec {
            input: InputSpec::OneHot(6),
            msg_in: 4,
            hidden: vec![5, 4],
            out: 2,
            dueling: 0,
        };
        let obs = Obs::Index(vec![0, 3, 5, 3, 1]);
        let msg = Array2::from_shape_fn((5, 4), |(i, j)| ((i + 2 * j) % 3) as f32 * 0.5);
        check_net(spec, obs, Some(msg));
    }

    /// The dueling head's backward (both streams, the mean-advantage
    /// subtraction) and the trunk below it, against finite differences.
    #[test]
    fn dueling_net_matches_finite_differences() {
        for hidden in [vec![5], vec![5, 4]] {
            let spec = NetSpec {
                input: InputSpec::OneHot(6),
                msg_in: 3,
                hidden,
                out: 3,
                dueling: 7,
            };
            let obs = Obs::Index(vec![0, 3, 5, 3, 1]);
            let msg = Array2::from_shape_fn((5, 3), |(i, j)| ((i + 2 * j) % 3) as f32 * 0.5);
            check_net(spec, obs, Some(msg));
        }
    }

    /// backward_to_first is the adjoint of forward_from_first: dL/dz against
    /// finite differences of sum(dout * out) in z, with and without a dueling head.
    #[test]
    fn backward_to_the_first_preactivation_matches_finite_differences() {
        for (hidden, dueling) in [(vec![5, 4], 0), (vec![5], 6), (vec![5, 4], 3)] {
            let spec = NetSpec {
                input: InputSpec::OneHot(4),
                msg_in: 2,
                hidden,
                out: 3,
                dueling,
            };
            let net = Net::new(spec, &mut rng_from_seed(4)).unwrap();
            let z = Array2::from_shape_fn((3, 5), |(i, j)| (i as f32 - 1.0) * 0.7 + j as f32 * 0.31 - 0.6);
            let dout = Array2::from_shape_fn((3, 3), |(i, j)| 0.5 - (i * 3 + j) as f32 * 0.13);
            let dz = net.backward_to_first(z.clone(), |out| {
                assert_eq!(out, &net.forward_from_first(z.clone()));
                dout.clone()
            });
            let f = |z: Array2<f32>| f64::from((net.forward_from_first(z) * &dout).sum());
            for i in 0..3 {
                for j in 0..5 {
                    let h = 1e-3;
                    let (mut up, mut down) = (z.clone(), z.clone());
                    up[[i, j]] += h;
                    down[[i, j]] -= h;
                    let fd = (f(up) - f(down)) / (2.0 * f64::from(h));
                    assert!(
                        (fd - f64::from(dz[[i, j]])).abs() < 2e-3,
                        "({i}, {j}): {} vs {fd}",
                        dz[[i, j]]
                    );
                }
            }
        }
    }

    /// The first layer is linear in the message: the output from
    /// first_preactivation(message 0) + m W_m is the forward at m, for
    /// one-hot and dense inputs, with and without a dueling head.
    #[test]
    fn forward_from_the_first_preactivation_is_the_forward() {
        for (input, dueling) in [(InputSpec::OneHot(6), 0), (InputSpec::Dense(4), 7)] {
            let spec = NetSpec {
                input,
                msg_in: 3,
                hidden: vec![5, 4],
                out: 2,
                dueling,
            };
            let net = Net::new(spec, &mut rng_from_seed(9)).unwrap();
            let obs = match input {
                InputSpec::OneHot(_) => Obs::Index(vec![0, 3, 5, 1]),
                InputSpec::Dense(_) => Obs::Dense(Array2::from_shape_fn((4, 4), |(i, j)| i as f32 * 0.3 - j as f32)),
            };
            let msg = Array2::from_shape_fn((4, 3), |(i, j)| ((i + j) % 2) as f32);
            let want = net.predict(obs.clone(), Some(msg.clone()));
            let z =
                net.first_preactivation(obs, Some(Array2::zeros((4, 3)))) + msg.dot(&net.message_weights().unwrap());
            let got = net.forward_from_first(z);
            for (a, b) in want.iter().zip(got.iter()) {
                assert!((a - b).abs() < 1e-5, "{want} vs {got}");
            }
        }
    }

    /// Q = V + A - mean(A): the advantage stream's output alone, read off with
    /// the value stream's output layer zeroed, has a row mean of 0 in Q; and
    /// adding a constant to every advantage (the output bias) changes no Q.
    #[test]
    fn dueling_head_subtracts_the_mean_advantage() {
        let spec = NetSpec {
            input: InputSpec::Dense(2),
            msg_in: 0,
            hidden: vec![4],
            out: 3,
            dueling: 5,
        };
        let mut net = Net::new(spec, &mut rng_from_seed(3)).unwrap();
        let x = Obs::Dense(Array2::from_shape_fn((4, 2), |(i, j)| i as f32 - j as f32 * 0.5));
        let d = net.dueling.unwrap();
        let vo = d.val_out;
        for i in vo.w..vo.w + vo.n_in + 1 {
            net.params[i] = 0.0;
        }
        let q = net.predict(x.clone(), None);
        for row in q.rows() {
            assert!(row.sum().abs() < 1e-5, "{row}");
        }
        let b = d.adv_out.b.unwrap();
        let before = net.predict(x.clone(), None);
        for i in b..b + 3 {
            net.params[i] += 1.5;
        }
        let after = net.predict(x, None);
        for (a, b) in before.iter().zip(after.iter()) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn dense_net_without_messages_matches_finite_differences() {
        let spec = NetSpec {
            input: InputSpec::Dense(3),
            msg_in: 0,
            hidden: vec![6],
            out: 3,
            dueling: 0,
        };
        let obs = Obs::Dense(Array2::from_shape_fn((4, 3), |(i, j)| {
            (i as f32 - 1.5) * 0.7 + j as f32 * 0.2
        }));
        check_net(spec, obs, None);
    }

    #[test]
    fn linear_layer_gradients_match_finite_differences() {
        let mut off = 0;
        let l = Linear::alloc(&mut off, 3, 2, true);
        let mut rng = rng_from_seed(4);
        let mut p: Vec<f32> = (0..off).map(|_| rng.random_range(-1.0..1.0)).collect();
        let x = Array2::from_shape_fn((4, 3), |(i, j)| (i * 3 + j) as f32 * 0.1 - 0.5);
        let c = Array2::from_shape_fn((4, 2), |(i, j)| (i + j) as f32 * 0.25 - 0.4);
        let loss = |p: &[f32], x: &Array2<f32>| -> f64 {
            let (y, _) = l.forward(p, x.clone());
            y.iter().zip(c.iter()).map(|(&a, &b)| f64::from(a * b)).sum()
        };
        let mut g = vec![0.0; off];
        let dx = l.backward(&p, x.view(), c.view(), &mut g, true).unwrap();
        let h = 1e-2;
        for i in 0..off {
            let o = p[i];
            p[i] = o + h;
            let lp = loss(&p, &x);
            p[i] = o - h;
            let lm = loss(&p, &x);
            p[i] = o;
            let fd = (lp - lm) / (2.0 * f64::from(h));
            assert!((fd - f64::from(g[i])).abs() < 1e-3, "w {i}");
        }
        for r in 0..4 {
            for k in 0..3 {
                let mut xp = x.clone();
                xp[[r, k]] += h;
                let mut xm = x.clone();
                xm[[r, k]] -= h;
                let fd = (loss(&p, &xp) - loss(&p, &xm)) / (2.0 * f64::from(h));
                assert!((fd - f64::from(dx[[r, k]])).abs() < 1e-3, "x ({r},{k})");
            }
        }
    }

    #[test]
    fn one_hot_gather_equals_the_dense_product() {
        let mut off = 0;
        let e = Embedding::alloc(&mut off, 5, 3);
        let p: Vec<f32> = (0..off).map(|i| i as f32 * 0.1).collect();
        let idx = [4usize, 0, 2];
        let mut y = Array2::zeros((3, 3));
        e.forward_add(&p, &idx, &mut y);
        let table = ArrayView2::from_shape((5, 3), &p[..15]).unwrap();
        let onehot = Array2::from_shape_fn((3, 5), |(r, c)| if idx[r] == c { 1.0 } else { 0.0 });
        assert_eq!(y, onehot.dot(&table));
    }

    #[test]
    fn soft_update_moves_target_by_tau() {
        let mut rng = rng_from_seed(2);
        let spec = NetSpec {
            input: InputSpec::Dense(2),
            msg_in: 0,
            hidden: vec![3],
            out: 1,
            dueling: 0,
        };
        let online = Net::new(spec.clone(), &mut rng).unwrap();
        let mut target = Net::new(spec, &mut rng).unwrap();
        let before = target.params.clone();
        target.soft_update_from(&online, 0.25);
        for ((t, b), o) in target.params.iter().zip(&before).zip(&online.params) {
            assert!((t - (0.25 * o + 0.75 * b)).abs() < 1e-6);
        }
    }

    #[test]
    fn clipping_bounds_the_norm_and_optimizers_descend() {
        let mut g = vec![3.0, 4.0];
        let n = clip_grad_norm(&mut g, 1.0);
        assert!((n - 5.0).abs() < 1e-6);
        assert!((g[0] - 0.6).abs() < 1e-6 && (g[1] - 0.8).abs() < 1e-6);
        // Minimise (p - 3)^2 with each optimizer: both must get close to 3.
        for kind in [OptimizerKind::Adam, OptimizerKind::Rmsprop] {
            let mut p = vec![0.0f32];
            let mut opt = Optimizer::new(kind, 0.05, 1);
            for _ in 0..2000 {
                let g = vec![2.0 * (p[0] - 3.0)];
                opt.step(&mut p, &g);
            }
            assert!((p[0] - 3.0).abs() < 0.1, "{kind:?}: {}", p[0]);
        }
    }

    #[test]
    fn saved_networks_round_trip_to_the_same_outputs() {
        let mut rng = rng_from_seed(8);
        let spec = NetSpec {
            input: InputSpec::OneHot(5),
            msg_in: 3,
            hidden: vec![4, 4],
            out: 2,
            dueling: 0,
        };
        let net = Net::new(spec, &mut rng).unwrap();
        let json = serde_json::to_string(&net.to_saved()).unwrap();
        let back = Net::from_saved(serde_json::from_str(&json).unwrap()).unwrap();
        let obs = Obs::Index(vec![0, 4, 2]);
        let msg = Array2::from_shape_fn((3, 3), |(i, j)| ((i + j) % 2) as f32);
        assert_eq!(
            net.predict(obs.clone(), Some(msg.clone())),
            back.predict(obs, Some(msg))
        );
        let mut bad = net.to_saved();
        bad.params.pop();
        assert!(Net::from_saved(bad).unwrap_err().to_string().contains("parameters"));
    }

    #[test]
    fn bad_shapes_are_errors() {
        let mut rng = rng_from_seed(0);
        let spec = NetSpec {
            input: InputSpec::OneHot(4),
            msg_in: 0,
            hidden: vec![],
            out: 2,
            dueling: 0,
        };
        assert!(Net::new(spec, &mut rng).is_err());
    }
}
