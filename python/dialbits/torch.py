"""disco's units inside a PyTorch graph.

The forward runs in Rust (``dialbits.units.train``: the same noise and bits as
disco's own trainers for the same seed); the backward is the unit's
closed-form surrogate derivative ``dm/dx`` at the drawn noise, returned by the
forward and multiplied element-wise by the incoming gradient. The units are
element-wise maps of (logit, noise), so their whole backward is that product:
nothing about a unit has to be written twice (once in Rust, once in torch),
and what the receivers' gradient does to the sender is what it does in disco.

>>> import torch, disco, dialbits.torch
>>> x = torch.tensor([[-1.0, 2.0]], requires_grad=True)
>>> m = dialbits.torch.discretize(x, "dru", dialbits.Generator(0))
>>> m.sum().backward()   # x.grad is sigmoid'(x + noise) / ... at the drawn noise

Only the pathwise units (all but ``reinforce`` and ``rial``) have a gradient
through their message; the others raise :class:`dialbits.DiscoError`.
"""

import numpy as np
import torch

from . import _core, units


class Discretize(torch.autograd.Function):
    """``m = unit(x)`` in training mode; ``dL/dx = dL/dm * dm/dx``."""

    @staticmethod
    def forward(ctx, x, unit, rng, sigma, tau):
        m, d = units.train(unit, x.detach().to("cpu", torch.float32).numpy(), rng, sigma, tau)
        ctx.save_for_backward(torch.from_numpy(d).to(x.device, x.dtype))
        return torch.from_numpy(m).to(x.device, x.dtype)

    @staticmethod
    def backward(ctx, grad):
        (d,) = ctx.saved_tensors
        return grad * d, None, None, None, None


class BitFlip(torch.autograd.Function):
    """The bit-flip channel; its derivative is -1 where a bit was flipped."""

    @staticmethod
    def forward(ctx, m, bits, p, k, rng):
        out, sign = units.bit_flip(m.detach().to("cpu", torch.float32).numpy(), bits, p, k, rng)
        ctx.save_for_backward(torch.from_numpy(sign).to(m.device, m.dtype))
        return torch.from_numpy(out).to(m.device, m.dtype)

    @staticmethod
    def backward(ctx, grad):
        (sign,) = ctx.saved_tensors
        return grad * sign, None, None, None, None


def discretize(x, unit, rng, training=True, sigma=2.0, tau=1.0):
    """The unit on logits ``x`` (rows, bits): training mode through
    :class:`Discretize`, evaluation mode without a gradient."""
    if not units.is_pathwise(unit):
        raise _core.DiscoError(
            f"invalid unit = {unit}: its gradient is a score function, not a derivative of its message; "
            "use dialbits.units.train for its d log p(m | x) / dx"
        )
    if x.dim() != 2:
        raise _core.DiscoError(f"invalid x = a tensor of {x.dim()} dimensions: expected (rows, bits)")
    if training:
        return Discretize.apply(x, unit, rng, sigma, tau)
    m = units.evaluate(unit, x.detach().to("cpu", torch.float32).numpy(), rng, sigma, tau)
    return torch.from_numpy(np.ascontiguousarray(m)).to(x.device, x.dtype)


def bit_flip(m, bits, p, k, rng):
    """The bit-flip channel on ``m`` (rows, slots * bits), differentiable."""
    return BitFlip.apply(m, bits, p, k, rng)
