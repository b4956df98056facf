"""Bad input is a dialbits.DiscoError (a ValueError) that says what was expected,
never a crash of the interpreter."""

import numpy as np
import pytest

import dialbits
from dialbits import DiscoError


def test_the_error_is_a_value_error():
    assert issubclass(DiscoError, ValueError)


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: dialbits.MatrixGameEnv(agents=1), "at least 2 agents"),
        (lambda: dialbits.MatrixGameEnv(numbers=1), "at least 2 numbers"),
        (lambda: dialbits.MatrixGameEnv(flip_prob=1.5), "probability"),
        (lambda: dialbits.MatrixGameEnv(bits=40, flip_prob=0.5), "at most 16 bits"),
        (lambda: dialbits.MatrixGameEnv(bits=0, flip_prob=0.5), "needs messages"),
        (lambda: dialbits.SpeakerListenerEnv(integration="v5"), "v3 or v4"),
        (lambda: dialbits.SpeakerListenerEnv(bits=0), "1 to 16 bits"),
        (lambda: dialbits.SwitchRiddleEnv(agents=2), "at least 3 prisoners"),
        (lambda: dialbits.MatrixGameEnv(render_mode="human"), "render_mode"),
        (lambda: dialbits.vector.MatrixGameBatch(0), "at least one copy"),
    ],
)
def test_a_bad_parameter_is_a_clear_error(make, words):
    with pytest.raises(DiscoError, match=words):
        make()


def test_negative_sizes_are_refused_by_python_itself():
    with pytest.raises(OverflowError):
        dialbits.vector.MatrixGameBatch(-1)


def matrix_actions(env, **override):
    acts = {a: {"message": np.zeros(env.bits, np.int8), "answer": 0} for a in env.agents}
    acts.update(override)
    return acts


def test_wrong_action_keys_name_the_missing_and_the_extra():
    env = dialbits.MatrixGameEnv(agents=3, numbers=4, bits=2)
    env.reset(seed=0)
    acts = matrix_actions(env)
    del acts["agent_1"]
    with pytest.raises(DiscoError, match=r"missing \['agent_1'\]"):
        env.step(acts)
    acts = matrix_actions(env, agent_9={"message": np.zeros(2, np.int8), "answer": 0})
    with pytest.raises(DiscoError, match="not live"):
        env.step(acts)
    with pytest.raises(DiscoError, match="expected a dict"):
        env.step([0, 0, 0])


def test_an_action_out_of_range_is_refused():
    env = dialbits.MatrixGameEnv(agents=3, numbers=4, bits=2)
    env.reset(seed=0)
    with pytest.raises(DiscoError, match="0 or 1"):
        env.step(matrix_actions(env, agent_0={"message": np.array([0, 2]), "answer": 0}))
    with pytest.raises(DiscoError, match=r"shape \(3,\)"):
        env.step(matrix_actions(env, agent_0={"message": np.array([0, 1, 1]), "answer": 0}))
    env.step(matrix_actions(env))
    with pytest.raises(DiscoError, match="answer of agent_2"):
        env.step(matrix_actions(env, agent_2={"message": np.zeros(2, np.int8), "answer": 2}))
    sl = dialbits.SpeakerListenerEnv()
    sl.reset(seed=0)
    with pytest.raises(DiscoError, match="0..5"):
        sl.step({"speaker_0": np.zeros(3, np.int8), "listener_0": 5})
    with pytest.raises(DiscoError, match="integer"):
        sl.step({"speaker_0": np.zeros(3, np.int8), "listener_0": 1.5})
    sw = dialbits.SwitchRiddleEnv()
    sw.reset(seed=0)
    with pytest.raises(DiscoError, match="'action' and 'message'"):
        sw.step({a: 1 for a in sw.agents})


def test_a_step_after_the_end_is_refused():
    env = dialbits.MatrixGameEnv(bits=0, agents=2, numbers=2)
    with pytest.raises(DiscoError, match="after the end"):
        env.step({"agent_0": 0, "agent_1": 0})
    env.reset(seed=1)
    env.step({"agent_0": 0, "agent_1": 1})
    with pytest.raises(DiscoError, match="after the end"):
        env.step({"agent_0": 0, "agent_1": 1})
    batch = dialbits.vector.MatrixGameBatch(2, 2, 2, 0)
    batch.reset(0)
    batch.answer(np.zeros((2, 2), np.int64))
    with pytest.raises(DiscoError, match="after the end"):
        batch.answer(np.zeros((2, 2), np.int64))


def test_a_bad_seed_is_refused():
    env = dialbits.MatrixGameEnv()
    for bad in (-1, 2**64, 1.5, "7"):
        with pytest.raises(DiscoError, match="seed"):
            env.reset(seed=bad)


def test_the_batches_check_their_arrays():
    b = dialbits.vector.MatrixGameBatch(4, 3, 4, 2)
    with pytest.raises(DiscoError, match="before its message round"):
        b.reset(0)
        b.answer(np.zeros((4, 3), np.int64))
    with pytest.raises(DiscoError, match=r"expected shape \[4, 3, 2\]"):
        b.transmit(np.zeros((4, 3, 3), np.float32))
    with pytest.raises(TypeError):
        b.transmit(np.zeros((4, 3), np.float32))
    s = dialbits.vector.SwitchRiddleBatch(2, 3, 1)
    with pytest.raises(DiscoError, match="before reset"):
        s.step(np.zeros((2, 3), np.int64), np.zeros((2, 3, 1), np.float32))
    with pytest.raises(DiscoError, match="before reset"):
        s.next_episode()
    s.reset(0)
    with pytest.raises(DiscoError, match=r"expected shape \[2\]"):
        s.next_episode(np.array([True]))


def test_the_units_check_their_inputs():
    g = dialbits.Generator(0)
    with pytest.raises(DiscoError, match="expected one of"):
        dialbits.units.train("dur", np.zeros((2, 2)), g)
    with pytest.raises(DiscoError, match="finite"):
        dialbits.units.train("dru", np.array([[np.nan, 0.0]]), g)
    with pytest.raises(DiscoError, match="sigma"):
        dialbits.units.train("dru", np.zeros((2, 2)), g, sigma=0.0)
    with pytest.raises(DiscoError, match="dimensions"):
        dialbits.units.train("dru", np.zeros((2, 2, 2)), g)
    with pytest.raises(DiscoError, match="blocks of bits"):
        dialbits.units.bit_flip(np.zeros((2, 5)), 3, 0.5, 1, g)
    with pytest.raises(DiscoError, match="flip"):
        dialbits.units.bit_flip(np.zeros((2, 6)), 3, 0.5, 4, g)
