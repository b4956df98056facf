"""The package's names and PettingZoo's public attributes."""

from importlib.metadata import metadata


def test_the_import_name_is_the_distributions():
    meta = metadata("dialbits")
    assert meta["Name"] == "dialbits"
    # The long description is python/README.md.
    body = meta.get_payload() or meta.get("Description", "")
    assert "import dialbits" in body


def test_spaces_are_public_dicts_by_agent(env_fn):
    env = env_fn()
    assert set(env.observation_spaces) == set(env.possible_agents)
    assert set(env.action_spaces) == set(env.possible_agents)
    for agent in env.possible_agents:
        assert env.observation_spaces[agent] == env.observation_space(agent)
        assert env.action_spaces[agent] == env.action_space(agent)
    # A copy: clearing it leaves the environment's spaces.
    env.observation_spaces.clear()
    assert env.observation_space(env.possible_agents[0]) is not None
    assert env.metadata["name"].startswith("dialbits_")


def test_the_speaker_listener_has_a_global_state():
    import numpy as np

    import dialbits

    env = dialbits.SpeakerListenerEnv(integration="v4", bits=2)
    obs, _ = env.reset(seed=3)
    s = env.state()
    assert env.state_space.contains(s)
    assert np.array_equal(s, np.concatenate([obs["speaker_0"], obs["listener_0"]]))
    obs, *_ = env.step({"speaker_0": np.array([1, 0]), "listener_0": 2})
    assert np.array_equal(env.state(), np.concatenate([obs["speaker_0"], obs["listener_0"]]))
    # One name for the physics option: the batch's and the CLI's.
    assert env.integration == "v4"
