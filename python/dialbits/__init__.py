"""disco from Python: DIAL's environments and discretization units, from disco's Rust core.

- :mod:`dialbits.envs`: the Matrix game, the error-correction game, MPE's
  speaker-listener and the Switch Riddle as PettingZoo ``ParallelEnv`` s.
- :mod:`dialbits.vector`: the same environments as batches of B copies, numpy
  arrays in and out, no Python loop per copy.
- :mod:`dialbits.units`: the discretization units (DRU, STE, GS, ST-DRU, ST-GS and
  the baselines) and the bit-flip channel as numpy functions.
- :mod:`dialbits.torch`: the units inside a PyTorch graph (needs torch).

Every bad input raises :class:`DiscoError` (a ``ValueError``) with a message
that says what was expected.
"""

from ._core import DiscoError, Generator  # noqa: F401
from . import envs, units, vector  # noqa: F401
from .envs import ErrorCorrectionEnv, MatrixGameEnv, SpeakerListenerEnv, SwitchRiddleEnv  # noqa: F401

__all__ = [
    "DiscoError",
    "Generator",
    "envs",
    "units",
    "vector",
    "MatrixGameEnv",
    "ErrorCorrectionEnv",
    "SpeakerListenerEnv",
    "SwitchRiddleEnv",
]
