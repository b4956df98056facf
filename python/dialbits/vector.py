"""The environments as batches: B copies stepped in one call, numpy arrays in and out.

Each class is disco's Rust batch itself (no Python loop per copy):

- :class:`MatrixGameBatch` ``(copies, agents=5, numbers=256, bits=8, flip_prob=0, flip_bits=1)``:
  ``reset(seed) -> numbers (B, N)``; ``transmit(messages (B, N, bits)) -> (heard (B, N, N-1, bits),
  d_heard/d_sent)``; ``answer(actions (B, N)) -> rewards (B, N)``; ``next_episode(mask=None)``.
- :class:`SpeakerListenerBatch` ``(copies, integration="v3")``: ``reset(seed) ->
  (speaker_obs (B, 3), listener_obs (B, 8))``; ``step(listener_actions (B,)) -> (speaker_obs,
  listener_obs, rewards (B,), truncated (B,))``; ``positions()``; ``next_episode(mask=None)``.
- :class:`SwitchRiddleBatch` ``(copies, agents=3, bits=1)``: ``reset(seed) -> (obs (B, n, 3),
  switch (B, n, bits))``; ``step(actions (B, n), messages (B, n, bits)) -> (obs, switch, rewards (B,),
  done (B,))``; ``next_episode(mask=None)``.

Seeds: ``reset(seed)`` starts copy ``b`` from ``seed + b``, so copy ``b`` is the
single environment of :mod:`dialbits.envs` reset with ``seed + b``, episode after
episode (``next_episode`` is its ``reset()`` without a seed). Copies whose
episode ended are restarted by ``next_episode(mask=done)``.
"""

from ._core import MatrixBatch as MatrixGameBatch  # noqa: F401
from ._core import SpeakerListenerBatch  # noqa: F401
from ._core import SwitchBatch as SwitchRiddleBatch  # noqa: F401

__all__ = ["MatrixGameBatch", "SpeakerListenerBatch", "SwitchRiddleBatch"]
