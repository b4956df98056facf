"""PettingZoo's and Gymnasium's own checks on every environment."""

import numpy as np
import pytest
import warnings

from gymnasium.utils import passive_env_checker as gym_checks

# Gymnasium's checks of a Box space (named with an underscore in 1.x, without in 0.x).
BOX_OBS = getattr(gym_checks, "check_box_observation_space", None) or gym_checks._check_box_observation_space
BOX_ACT = getattr(gym_checks, "check_box_action_space", None) or gym_checks._check_box_action_space
from pettingzoo.test import parallel_api_test, parallel_seed_test

import dialbits


def test_parallel_api(env_fn):
    parallel_api_test(env_fn(), num_cycles=200)


def test_parallel_seed(env_fn):
    parallel_seed_test(env_fn, num_cycles=200)


def test_spaces_are_gymnasium_spaces_that_hold_every_observation(env_fn):
    env = env_fn()
    for agent in env.possible_agents:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # Gymnasium's checker warns; here a warning fails
            gym_checks.check_space(env.observation_space(agent), "observation", BOX_OBS)
            gym_checks.check_space(env.action_space(agent), "action", BOX_ACT)
    obs, _ = env.reset(seed=3)
    for episode in range(3):
        while env.agents:
            for a, o in obs.items():
                assert env.observation_space(a).contains(o), f"{a}'s observation {o} is outside its space"
                with warnings.catch_warnings():
                    warnings.simplefilter("error")
                    gym_checks.check_obs(o, env.observation_space(a), "step")
            actions = {a: env.action_space(a).sample() for a in env.agents}
            obs, rewards, terms, truncs, infos = env.step(actions)
            for a, o in obs.items():
                assert env.observation_space(a).contains(o)
        obs, _ = env.reset()


def test_a_seed_names_an_episode_and_the_next_reset_another():
    env = dialbits.MatrixGameEnv()
    first, _ = env.reset(seed=42)
    second, _ = env.reset()
    again, _ = env.reset(seed=42)
    numbers = lambda o: [int(v["number"]) for v in o.values()]
    assert numbers(first) == numbers(again)
    assert numbers(first) != numbers(second)


def test_speaker_listener_renders_its_scene():
    env = dialbits.SpeakerListenerEnv(render_mode="rgb_array")
    env.reset(seed=1)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    # the three landmark colours and the black ring of the goal are drawn
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert {(166, 38, 38), (38, 166, 38), (38, 38, 166), (0, 0, 0)} <= colours
    for _ in range(5):
        env.step({"speaker_0": np.array([1, 0, 1], dtype=np.int8), "listener_0": 2})
    assert not np.array_equal(env.render(), img), "the listener moved (+x five times): the picture changes"
    assert dialbits.SpeakerListenerEnv().render() is None, "no render mode, no picture"
