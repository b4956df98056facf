"""The discretization units and the bit-flip channel as numpy functions.

Each function takes an explicit :class:`dialbits.Generator` (disco's ChaCha8
stream, seeded): the same seed gives the same noise, and so the same bits, as
disco's Rust side.

>>> import numpy as np, disco
>>> x = np.array([[-3.0, 0.5, 4.0]], dtype=np.float32)
>>> m, dm_dx = dialbits.units.train("ste", x, dialbits.Generator(7))
>>> m.tolist()
[[0.0, 1.0, 1.0]]
"""

import numpy as np

from . import _core

#: The units' names, in disco's table order (the paper's five, then the baselines and the others).
NAMES = tuple(_core.unit_names())


def _logits(x):
    x = np.asarray(x, dtype=np.float32)
    if x.ndim == 1:
        return x[None, :], True
    if x.ndim != 2:
        raise _core.DiscoError(f"invalid x = an array of {x.ndim} dimensions: expected (rows, bits) or (bits,)")
    return np.ascontiguousarray(x), False


def train(unit, x, rng, sigma=2.0, tau=1.0):
    """Training mode: ``(m, dm_dx)``, the messages (noise and relaxation on) and the
    surrogate derivative the unit's backward multiplies the message's gradient
    by, both at the noise drawn from ``rng`` (one draw per element, row-major)."""
    x, flat = _logits(x)
    m, d = _core.unit_train(unit, x, rng, sigma, tau)
    return (m[0], d[0]) if flat else (m, d)


def evaluate(unit, x, rng, sigma=2.0, tau=1.0):
    """Evaluation mode: the messages as the receivers get them at test time (hard
    0/1 bits for the paper's units; GS and ST-GS still sample, from ``rng``)."""
    x, flat = _logits(x)
    m = _core.unit_eval(unit, x, rng, sigma, tau, "eval")
    return m[0] if flat else m


def is_pathwise(unit):
    """Whether the unit's gradient goes through its message (all but the
    score-function units, ``reinforce`` and ``rial``)."""
    return _core.unit_is_pathwise(unit)


def bit_flip(m, bits, p, k, rng):
    """The bit-flip channel: ``m`` is (rows, slots * bits), one message copy per
    block of ``bits`` columns; each copy is corrupted with probability ``p`` by
    ``k`` distinct flipped bits (m -> 1 - m). Returns the received messages and
    their derivative by the sent ones (1, or -1 where a bit was flipped)."""
    m = np.ascontiguousarray(np.asarray(m, dtype=np.float32))
    if m.ndim != 2:
        raise _core.DiscoError(f"invalid m = an array of {m.ndim} dimensions: expected (rows, slots * bits)")
    return _core.bit_flip(m, bits, p, k, rng)
