"""The route MARL libraries load PettingZoo tasks by: TorchRL's
``PettingZooWrapper`` wraps every environment and its ``check_env_specs``
passes (a rollout whose data match the specs the wrapper read off our
spaces). Runs where TorchRL is installed, and must run in CI
(``DISCO_TEST_TORCHRL=1``)."""

import os
import warnings

import pytest

if os.environ.get("DISCO_TEST_TORCHRL"):
    import torchrl  # noqa: F401
else:
    pytest.importorskip("torchrl")

from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402


def test_torchrl_wraps_every_environment(env_fn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = PettingZooWrapper(env=env_fn(), use_mask=False, categorical_actions=True, seed=0)
        check_env_specs(env)
    # Every agent of ours is in one of the wrapper's groups.
    grouped = {a for agents in env.group_map.values() for a in agents}
    assert grouped == set(env_fn().possible_agents)
