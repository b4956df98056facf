//! The two-input Q-network [`Net`] (plain or dueling head), its specs,
//! observations, caches and saved form.

use super::*;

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

/// Which family a [`Net`] belongs to: its hidden activation and its initialiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetModel {
    /// Ours: ReLU hidden layers; every weight and bias U(+-1/sqrt(fan_in)),
    /// PyTorch's default for a linear layer.
    #[default]
    Dial,
    /// RLlib 1.x's default model for DQN (the book's choices page cites the
    /// files): tanh hidden layers (`fcnet_activation`) whose weights are
    /// `normc_initializer(1.0)` (each unit's incoming weights a standard
    /// normal draw scaled to L2 norm 1) and biases 0; a plain output layer
    /// (a logits layer, the C-Net's) `normc_initializer(0.01)`, bias 0; a
    /// dueling head's layers (`SlimFC`'s default) Xavier-uniform,
    /// U(+-sqrt(6 / (fan_in + fan_out))), biases 0, its hidden layer ReLU.
    Rllib,
}

crate::named::named!(NetModel, "model", [Dial => "dial", Rllib => "rllib"]);

impl NetModel {
    /// RLlib's `fcnet_hiddens` default, both networks' hidden layers under `rllib`.
    pub const RLLIB_HIDDEN: [usize; 2] = [256, 256];

    /// Whether this is our own model (the default, not written in saved specs).
    pub fn is_dial(&self) -> bool {
        *self == NetModel::Dial
    }

    /// The hidden widths of a network: `dial` the given ones, `rllib` RLlib's.
    pub fn hidden(self, dial: Vec<usize>) -> Vec<usize> {
        match self {
            NetModel::Dial => dial,
            NetModel::Rllib => NetModel::RLLIB_HIDDEN.to_vec(),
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
    /// The family: ReLU and PyTorch's initialiser, or RLlib's tanh and its
    /// initialisers ([`NetModel`]; tanh replaces every trunk ReLU, the
    /// dueling head keeps its own).
    #[serde(default, skip_serializing_if = "NetModel::is_dial")]
    pub model: NetModel,
}

pub(super) fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// The dueling head's four layers (see [`NetSpec`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(super) struct Dueling {
    pub(super) adv_hidden: Linear,
    pub(super) adv_out: Linear,
    pub(super) val_hidden: Linear,
    pub(super) val_out: Linear,
}

/// The dueling head's activations: each stream's hidden layer (after its ReLU).
#[derive(Debug, Clone)]
pub(super) struct DuelingCache {
    pub(super) adv: Array2<f32>,
    pub(super) val: Array2<f32>,
}

impl Dueling {
    pub(super) fn alloc(off: &mut usize, features: usize, width: usize, out: usize) -> Self {
        Self {
            adv_hidden: Linear::alloc(off, features, width, true),
            adv_out: Linear::alloc(off, width, out, true),
            val_hidden: Linear::alloc(off, features, width, true),
            val_out: Linear::alloc(off, width, 1, true),
        }
    }

    pub(super) fn init(&self, p: &mut [f32], rng: &mut Rng) {
        for l in [self.adv_hidden, self.adv_out, self.val_hidden, self.val_out] {
            l.init(p, l.n_in, rng);
        }
    }

    pub(super) fn stream(hidden: &Linear, out: &Linear, p: &[f32], x: ArrayView2<f32>) -> (Array2<f32>, Array2<f32>) {
        let mut h = Array2::zeros((x.nrows(), hidden.n_out));
        hidden.forward_act(p, x, &mut h, true);
        let mut y = Array2::zeros((x.nrows(), out.n_out));
        out.forward_into(p, h.view(), &mut y, false);
        (h, y)
    }

    /// Q = V + A - mean(A), row by row.
    pub(super) fn forward(&self, p: &[f32], x: ArrayView2<f32>) -> (Array2<f32>, DuelingCache) {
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
    pub(super) fn backward(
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
    pub(super) fn copy_from(&mut self, obs: ObsRef) {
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
pub(super) trait FitCopy {
    fn fit_copy(&mut self, src: ArrayView2<f32>);
}

impl FitCopy for Array2<f32> {
    fn fit_copy(&mut self, src: ArrayView2<f32>) {
        fit(self, src.nrows(), src.ncols()).assign(&src);
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(super) enum Encoder {
    OneHot(Embedding),
    Dense(Linear),
}

/// The two-input network (see the module doc), parameters in one flat vector.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Net {
    pub(super) spec: NetSpec,
    pub(super) encoder: Encoder,
    pub(super) msg: Option<Linear>,
    pub(super) b0: usize,
    pub(super) trunk: Vec<Linear>,
    #[serde(default)]
    pub(super) dueling: Option<Dueling>,
    /// The parameters, flat.
    pub params: Vec<f32>,
}

/// Cache of a [`Net`] forward, and the backward's buffers. Kept by a trainer
/// between iterations, its arrays are reused whenever the batch keeps its size.
#[derive(Debug, Clone, Default)]
pub struct NetCache {
    pub(super) obs: Obs,
    pub(super) msg: Option<Array2<f32>>,
    /// Post-ReLU activations feeding each trunk layer (and, with a dueling
    /// head, the head's input last).
    pub(super) acts: Vec<Array2<f32>>,
    pub(super) head: Option<DuelingCache>,
    /// The output of the last forward.
    pub(super) out: Array2<f32>,
    /// The backward's gradients at each trunk layer's input (pre-ReLU).
    pub(super) d: Vec<Array2<f32>>,
    /// dL/dmsg of the last backward that asked for it.
    pub(super) dmsg: Array2<f32>,
    /// The dueling head's gradient at its input (pre-ReLU), when it has one.
    pub(super) head_d: Option<Array2<f32>>,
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

    pub(super) fn init(&mut self, rng: &mut Rng) {
        if self.spec.model == NetModel::Rllib {
            return self.init_rllib(rng);
        }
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

    /// RLlib's initialisers ([`NetModel::Rllib`]): the first layer's
    /// observation and message weights are one layer of RLlib's (its input is
    /// the two concatenated), so each unit's incoming weights over both are
    /// normalised together; then the trunk, the output or the dueling head.
    fn init_rllib(&mut self, rng: &mut Rng) {
        let h0 = self.spec.hidden[0];
        let (n_obs, n_msg) = (self.spec.input.width(), self.spec.msg_in);
        let first = normc(n_obs + n_msg, h0, 1.0, rng);
        let (obs_w, msg_w) = first.split_at(n_obs * h0);
        let p = &mut self.params;
        let obs_at = match &self.encoder {
            Encoder::OneHot(e) => e.w,
            Encoder::Dense(l) => l.w,
        };
        p[obs_at..obs_at + obs_w.len()].copy_from_slice(obs_w);
        if let Some(m) = &self.msg {
            p[m.w..m.w + msg_w.len()].copy_from_slice(msg_w);
        }
        p[self.b0..self.b0 + h0].fill(0.0);
        let last = self.trunk.len().saturating_sub(1);
        for (i, l) in self.trunk.iter().enumerate() {
            // Without a dueling head the trunk's last layer is the output (the logits layer).
            let std = if self.dueling.is_none() && i == last { 0.01 } else { 1.0 };
            l.init_with(p, &normc(l.n_in, l.n_out, std, rng));
        }
        if let Some(d) = &self.dueling {
            for l in [d.adv_hidden, d.adv_out, d.val_hidden, d.val_out] {
                l.init_with(p, &xavier_uniform(l.n_in, l.n_out, rng));
            }
        }
    }

    /// Whether the trunk's activation is tanh (RLlib's model) rather than ReLU.
    fn tanh(&self) -> bool {
        self.spec.model == NetModel::Rllib
    }

    /// The trunk's activation in place.
    fn activate(&self, z: &mut Array2<f32>) {
        if self.tanh() {
            tanh_in_place(z);
        } else {
            relu_in_place(z);
        }
    }

    /// From dL/d(activation) to dL/d(pre-activation), given the activations.
    fn activation_backward(&self, d: &mut Array2<f32>, act: &Array2<f32>) {
        if self.tanh() {
            tanh_backward(d, act);
        } else {
            relu_backward(d, act);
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
    /// then the activation when `activate` (a ReLU fused into the last product).
    pub(super) fn first_layer_into(&self, obs: &Obs, msg: Option<&Array2<f32>>, z: &mut Array2<f32>, activate: bool) {
        let relu = activate && !self.tanh();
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
        if activate && self.tanh() {
            tanh_in_place(z);
        }
    }

    /// The trunk and head from `cache.acts[0]` (the first hidden layer's
    /// activations) to `cache.out`. Without a dueling head the trunk's last
    /// layer is the output (no ReLU).
    pub(super) fn trunk_in(&self, cache: &mut NetCache) {
        let p = &self.params;
        let rows = cache.acts[0].nrows();
        for (i, l) in self.trunk.iter().enumerate() {
            let (below, above) = cache.acts.split_at_mut(i + 1);
            let x = below[i].view();
            match above.first_mut() {
                Some(y) => {
                    let y = fit(y, rows, l.n_out);
                    l.forward_act(p, x, y, !self.tanh());
                    if self.tanh() {
                        tanh_in_place(y);
                    }
                }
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
    pub(super) fn cache_from_first(&self, mut z: Array2<f32>) -> NetCache {
        self.activate(&mut z);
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
    pub(super) fn trunk_backward_in(&self, cache: &mut NetCache, dout: ArrayView2<f32>, g: &mut [f32]) {
        let p = &self.params;
        let rows = dout.nrows();
        cache.head_d = match (&self.dueling, &cache.head) {
            (Some(head), Some(hc)) => {
                let features = cache.acts.last().expect("at least one activation");
                let mut d = head.backward(p, features.view(), hc, dout, g);
                self.activation_backward(&mut d, features);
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
            if self.tanh() {
                l.backward_into(p, x.view(), dy, g, Some(dx.view_mut()));
                tanh_backward(dx, x);
            } else {
                l.backward_through_relu(p, x.view(), dy, g, dx.view_mut());
            }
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
