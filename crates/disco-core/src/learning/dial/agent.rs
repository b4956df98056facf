//! What both DIAL trainers share: a network with its optimizer and gradient
//! buffer, updated with clipping; and the message path (C-Net logits -> unit ->
//! channel, and back).

use ndarray::{Array2, ArrayView2};

use crate::communication::channel::{Channel, ChannelCache};
use crate::communication::units::{DiscretizationUnit, UnitCache};
use crate::error::Result;
use crate::learning::config::TrainConfig;
use crate::networks::{ClipMode, Net, NetSpec, Optimizer};
use crate::rng::Rng;

/// A network being trained: parameters, optimizer state, gradient buffer.
#[derive(Debug, Clone)]
pub struct Learner {
    /// The network.
    pub net: Net,
    opt: Optimizer,
    weight_decay: f32,
    clip: ClipMode,
    /// dL/dtheta, accumulated by backward passes since the last step. Write
    /// into it only after [`Learner::zero_grad`] (which skips the clearing
    /// when the last step already left it zero).
    pub grad: Vec<f32>,
    /// `grad` is all zeros: the last step cleared it and nothing has been
    /// handed it since (so [`Learner::zero_grad`] has nothing to do).
    cleared: bool,
}

impl Learner {
    /// A fresh network of `spec` with the configured optimizer.
    pub fn new(spec: NetSpec, cfg: &TrainConfig, rng: &mut Rng) -> Result<Self> {
        let net = Net::new(spec, rng)?;
        Ok(Self {
            opt: Optimizer::with_params(cfg.optimizer, cfg.lr, net.n_params(), cfg.optimizer_params()),
            weight_decay: cfg.weight_decay,
            clip: cfg.clip,
            grad: net.zero_grad(),
            cleared: true,
            net,
        })
    }

    /// Clears the gradient.
    pub fn zero_grad(&mut self) {
        if !self.cleared {
            self.grad.iter_mut().for_each(|g| *g = 0.0);
        }
        // The caller accumulates into it next.
        self.cleared = false;
    }

    /// Clips the gradient (its norm or each component, by the config's
    /// `clip`; a limit of 0: no clipping), adds the L2 weight decay
    /// `weight_decay * theta` (as PyTorch's optimizers do, after the clip) and
    /// takes one optimizer step, which leaves the gradient cleared.
    pub fn step(&mut self, clip: f32) {
        clip_and_decay(&self.net.params, &mut self.grad, (self.clip, clip), self.weight_decay);
        self.opt.step_and_clear(&mut self.net.params, &mut self.grad);
        self.cleared = true;
    }
}

/// The gradient as the optimizer takes it: clipped, then the weight decay added.
fn clip_and_decay(params: &[f32], grad: &mut [f32], (mode, limit): (ClipMode, f32), weight_decay: f32) {
    mode.apply(grad, limit);
    if weight_decay > 0.0 {
        grad.iter_mut()
            .zip(params.iter())
            .for_each(|(g, &p)| *g += weight_decay * p);
    }
}

/// One update of a flat parameter vector, as every trainer takes it: clip the
/// gradient (`(mode, limit)`, a limit of 0: no clipping), add the L2 weight
/// decay `weight_decay * theta` (after the clip, as PyTorch does), step.
pub fn update(
    opt: &mut Optimizer,
    params: &mut [f32],
    grad: &mut [f32],
    (mode, limit): (ClipMode, f32),
    weight_decay: f32,
) {
    clip_and_decay(params, grad, (mode, limit), weight_decay);
    opt.step(params, grad);
}

/// The unit's and channel's caches of one message forward, and the message
/// path's buffers (reused between iterations by a trainer that keeps one).
#[derive(Debug, Default)]
pub struct MessageCache {
    unit: UnitCache,
    pub(super) channel: ChannelCache,
    pub(super) sent: Array2<f32>,
    pub(super) routed: Array2<f32>,
    pub(super) received: Array2<f32>,
    d_routed: Array2<f32>,
    d_sent: Array2<f32>,
    d_logits: Array2<f32>,
}

impl MessageCache {
    /// The unit's derivative slot of the last forward: for the
    /// score-function unit, d/dx log p(m | x) at the messages sent.
    pub fn score(&self) -> &Array2<f32> {
        &self.unit.dm_dx
    }
}

/// Training-mode message path for messages already laid out as the receivers get
/// them (rows x slots*bits): unit forward with fresh noise, then the channel.
/// `route` maps the unit's output (one row per sender) to the receivers' layout.
pub fn send_train(
    unit: &DiscretizationUnit,
    channel: &Channel,
    logits: ArrayView2<f32>,
    bits: usize,
    route: impl FnOnce(ArrayView2<f32>) -> Array2<f32>,
    rng: &mut Rng,
) -> (Array2<f32>, MessageCache) {
    let mut cache = MessageCache::default();
    let received = send_train_in(unit, channel, logits, bits, |m, out| *out = route(m), rng, &mut cache).clone();
    (received, cache)
}

/// [`send_train`] in `cache`'s reused buffers; `route` writes the receivers'
/// layout into its second argument. Returns the received messages.
pub fn send_train_in<'c>(
    unit: &DiscretizationUnit,
    channel: &Channel,
    logits: ArrayView2<f32>,
    bits: usize,
    route: impl FnOnce(ArrayView2<f32>, &mut Array2<f32>),
    rng: &mut Rng,
    cache: &'c mut MessageCache,
) -> &'c Array2<f32> {
    unit.forward_train_into(logits, rng, &mut cache.sent, &mut cache.unit);
    route(cache.sent.view(), &mut cache.routed);
    channel.forward_into(cache.routed.view(), bits, rng, &mut cache.received, &mut cache.channel);
    &cache.received
}

/// The adjoint of [`send_train_in`], in the same buffers: dL/dlogits from
/// dL/dreceived; `unroute` (the adjoint of `route`) writes into its second argument.
pub fn send_backward_in<'c>(
    unit: &DiscretizationUnit,
    channel: &Channel,
    cache: &'c mut MessageCache,
    d_received: ArrayView2<f32>,
    unroute: impl FnOnce(ArrayView2<f32>, &mut Array2<f32>),
) -> &'c Array2<f32> {
    channel.backward_into(&cache.channel, d_received, &mut cache.d_routed);
    unroute(cache.d_routed.view(), &mut cache.d_sent);
    unit.backward_into(&cache.unit, cache.d_sent.view(), &mut cache.d_logits);
    &cache.d_logits
}

/// The score-function method's dL/dlogits, in `cache`'s buffers: each
/// sender row's score d/dx log p(m | x) (the unit's derivative slot) times
/// its weight `(L - b) / rows`, plus the entropy bonus's gradient
/// `entropy_coef sigmoid'(x) x / rows` (minus the entropy's derivative).
pub fn score_backward_in<'c>(
    cache: &'c mut MessageCache,
    logits: ArrayView2<f32>,
    weights: &[f32],
    (entropy_coef, scale): (f32, f32),
) -> &'c Array2<f32> {
    let (rows, bits) = logits.dim();
    let out = crate::networks::fit(&mut cache.d_logits, rows, bits);
    for (r, (mut o, (score, x))) in out
        .rows_mut()
        .into_iter()
        .zip(cache.unit.dm_dx.rows().into_iter().zip(logits.rows()))
        .enumerate()
    {
        for ((o, &sc), &x) in o.iter_mut().zip(score).zip(x) {
            let s = 1.0 / (1.0 + (-x).exp());
            *o = weights[r] * sc + entropy_coef * scale * s * (1.0 - s) * x;
        }
    }
    &cache.d_logits
}

/// The running-mean baseline of the score-function method: `b <- b + rate
/// (mean - b)` after a step, the first step setting it to its batch's mean.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningBaseline {
    /// The current value (`None` before the first step).
    pub value: Option<f64>,
}

impl RunningBaseline {
    /// The baseline for this step's estimate (0 before the first step, or
    /// without a baseline).
    pub fn get(&self, kind: crate::learning::dqn::ReinforceBaseline) -> f64 {
        match kind {
            crate::learning::dqn::ReinforceBaseline::None => 0.0,
            crate::learning::dqn::ReinforceBaseline::Mean => self.value.unwrap_or(0.0),
        }
    }

    /// Folds in a step's mean sender loss.
    pub fn update(&mut self, mean: f64, rate: f32) {
        self.value = Some(match self.value {
            None => mean,
            Some(b) => b + f64::from(rate) * (mean - b),
        });
    }
}

/// The adjoint of [`send_train`]: dL/dlogits from dL/dreceived; `unroute` is the
/// adjoint of the forward's `route`.
pub fn send_backward(
    unit: &DiscretizationUnit,
    channel: &Channel,
    cache: &MessageCache,
    d_received: ArrayView2<f32>,
    unroute: impl FnOnce(ArrayView2<f32>) -> Array2<f32>,
) -> Array2<f32> {
    let dm = unroute(channel.backward(&cache.channel, d_received).view());
    unit.backward(&cache.unit, dm.view())
}

/// Puts `unit` on its schedule for training iteration `iteration` (a unit
/// whose sigma or tau decays is rebuilt at the iteration's values; with
/// constant parameters, the default, nothing changes).
pub fn schedule_unit(unit: &mut DiscretizationUnit, cfg: &TrainConfig, iteration: usize) {
    if cfg.has_unit_schedule() {
        *unit = unit
            .kind()
            .build(cfg.unit_params_at(iteration))
            .expect("a schedule stays between two checked values");
    }
}

/// The channel a trained run of `unit` gets when given `channel` (the
/// `evaluate` binary's flags): the no-communication baseline's stays cut; the
/// channel is checked against the message size.
pub fn channel_for(unit: crate::communication::units::UnitKind, channel: Channel, bits: usize) -> Result<Channel> {
    let channel = unit.channel(channel);
    channel.check(bits)?;
    Ok(channel)
}

/// Mean |x| of a batch of logits (the paper's communication amplitude).
pub fn amplitude(x: &Array2<f32>) -> f64 {
    f64::from(x.iter().map(|v| v.abs()).sum::<f32>()) / x.len().max(1) as f64
}

/// The greedy action of row `r` of a Q-value batch (the first of equal maxima).
pub fn greedy(q: ArrayView2<f32>, r: usize) -> usize {
    let row = q.row(r);
    let mut best = 0;
    for (i, &v) in row.iter().enumerate() {
        if v > row[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::networks::{InputSpec, NetModel, OptimizerKind};
    use crate::rng::rng_from_seed;

    /// With a zero loss gradient, one SGD step with weight decay w shrinks
    /// every parameter by the factor 1 - lr w (the L2 penalty's gradient w theta).
    #[test]
    fn weight_decay_adds_w_theta_to_the_gradient() {
        let cfg = TrainConfig {
            optimizer: OptimizerKind::Sgd,
            lr: 0.1,
            weight_decay: 0.5,
            ..TrainConfig::default()
        };
        let spec = NetSpec {
            input: InputSpec::Dense(3),
            msg_in: 0,
            hidden: vec![4],
            out: 2,
            dueling: 0,
            model: NetModel::Dial,
        };
        let mut l = Learner::new(spec, &cfg, &mut rng_from_seed(1)).unwrap();
        let before = l.net.params.clone();
        l.zero_grad();
        l.step(0.0);
        for (a, b) in l.net.params.iter().zip(&before) {
            assert!((a - b * (1.0 - 0.1 * 0.5)).abs() < 1e-7, "{a} vs {b}");
        }
    }

    /// A learner's step (which clears the gradient in Adam's pass and lets
    /// the next zero_grad skip its pass) moves the parameters to the same
    /// bits as the plain update followed by a zeroing, step after step, with
    /// the clip on; and leaves the gradient at zeros.
    #[test]
    fn the_clearing_step_is_the_plain_update_then_a_zeroing() {
        let cfg = TrainConfig::default();
        let spec = NetSpec {
            input: InputSpec::OneHot(7),
            msg_in: 3,
            hidden: vec![5, 4],
            out: 2,
            dueling: 0,
            model: NetModel::Dial,
        };
        let mut fused = Learner::new(spec, &cfg, &mut rng_from_seed(2)).unwrap();
        let mut plain = fused.clone();
        let mut rng = rng_from_seed(3);
        for step in 0..6 {
            fused.zero_grad();
            plain.grad.iter_mut().for_each(|g| *g = 0.0);
            for (f, p) in fused.grad.iter_mut().zip(plain.grad.iter_mut()) {
                let g: f32 = rand::Rng::random_range(&mut rng, -3.0..3.0);
                *f += g;
                *p += g;
            }
            // A limit the gradient's norm exceeds: the clip scales it.
            fused.step(0.5);
            update(
                &mut plain.opt,
                &mut plain.net.params,
                &mut plain.grad,
                (plain.clip, 0.5),
                0.0,
            );
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fused.net.params), bits(&plain.net.params), "step {step}");
            assert!(
                fused.grad.iter().all(|&g| g == 0.0),
                "step {step} left the gradient cleared"
            );
        }
    }
}
