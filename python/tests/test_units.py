"""The units and the channel from Python: the Rust side's bits for the same seed,
and the train/eval semantics each unit promises."""

import json
import os

import numpy as np
import pytest

import dialbits
from dialbits import units

FIXTURE = json.load(open(os.path.join(os.path.dirname(__file__), "fixtures", "same_bits.json")))
PAPER = ["dru", "ste", "gs", "st-dru", "st-gs"]


def as_f32(bit_patterns, shape):
    return np.array(bit_patterns, dtype=np.uint32).view(np.float32).reshape(shape)


def bits_of(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32).ravel().tolist()


def logits():
    return np.array(FIXTURE["logits"], dtype=np.float32).reshape(FIXTURE["logits_shape"])


@pytest.mark.parametrize("unit", sorted(FIXTURE["units"]))
def test_every_unit_gives_the_rust_sides_bits_for_the_same_seed(unit):
    want = FIXTURE["units"][unit]
    m, d = units.train(unit, logits(), dialbits.Generator(FIXTURE["train_seed"]))
    assert bits_of(m) == want["train"]
    assert bits_of(d) == want["dm_dx"]
    e = units.evaluate(unit, logits(), dialbits.Generator(FIXTURE["eval_seed"]))
    assert bits_of(e) == want["eval"]


def test_every_unit_of_the_rust_table_is_in_the_fixture():
    assert set(units.NAMES) == set(FIXTURE["units"])
    assert set(PAPER) <= set(units.NAMES)


def test_the_channel_gives_the_rust_sides_bits():
    f = FIXTURE["bit_flip"]
    sent = as_f32(f["sent"], f["shape"])
    out, sign = units.bit_flip(sent, f["bits"], f["p"], f["k"], dialbits.Generator(f["seed"]))
    assert bits_of(out) == f["received"] and bits_of(sign) == f["sign"]
    flipped = sign == -1
    assert np.array_equal(out[flipped], 1 - sent[flipped]) and np.array_equal(out[~flipped], sent[~flipped])
    # each 3-bit copy has 0 or exactly k = 1 flipped bit
    per_copy = flipped.reshape(-1, f["bits"]).sum(axis=1)
    assert set(per_copy.tolist()) <= {0, 1}


def test_the_environments_first_episodes_are_the_rust_ones():
    numbers, _ = dialbits.vector.MatrixGameBatch(1, 5, 256, 8).reset(42), None
    assert numbers[0].tolist() == FIXTURE["matrix_5_256_seed_42"]
    s, l = dialbits.vector.SpeakerListenerBatch(1, "v4").reset(42)
    want = FIXTURE["speaker_listener_v4_seed_42"]
    assert bits_of(s[0]) == want["speaker"] and bits_of(l[0]) == want["listener"]
    env = dialbits.SwitchRiddleEnv(agents=4)
    obs, _ = env.reset(seed=42)
    rooms = []
    while env.agents:
        rooms.append(next(i for i, a in enumerate(env.agents) if obs[a]["in_room"] == 1))
        acts = {a: {"action": 0, "message": np.zeros(1, np.int8)} for a in env.agents}
        obs, *_ = env.step(acts)
    assert rooms == FIXTURE["switch_4_seed_42_schedule"][: len(rooms)] and len(rooms) == env.days


@pytest.mark.parametrize("unit", PAPER)
def test_evaluation_sends_hard_bits(unit):
    x = np.random.default_rng(0).normal(0, 3, (64, 8)).astype(np.float32)
    e = units.evaluate(unit, x, dialbits.Generator(1))
    assert set(np.unique(e).tolist()) <= {0.0, 1.0}


@pytest.mark.parametrize("unit", ["dru", "ste", "st-dru"])
def test_the_deterministic_units_evaluate_to_the_sign_of_the_logit(unit):
    x = np.array([[-2.0, -0.1, 0.1, 3.0]], dtype=np.float32)
    assert units.evaluate(unit, x, dialbits.Generator(1)).tolist() == [[0.0, 0.0, 1.0, 1.0]]


def test_training_mode_is_soft_for_the_relaxed_units_and_hard_for_the_straight_through_ones():
    x = np.random.default_rng(1).normal(0, 1, (256, 8)).astype(np.float32)
    for unit in ("dru", "gs"):
        m, d = units.train(unit, x, dialbits.Generator(2))
        assert ((m > 0) & (m < 1)).mean() > 0.9, f"{unit} trains on relaxed messages"
        assert (d > 0).all()
    for unit in ("ste", "st-dru", "st-gs"):
        m, d = units.train(unit, x, dialbits.Generator(2))
        assert set(np.unique(m).tolist()) <= {0.0, 1.0}, f"{unit} sends hard bits in training too"
    # STE: the identity as its backward
    _, d = units.train("ste", x, dialbits.Generator(2))
    assert np.array_equal(d, np.ones_like(d))


def test_the_noise_comes_from_the_generator():
    x = np.zeros((4, 8), dtype=np.float32)
    a, _ = units.train("dru", x, dialbits.Generator(3))
    b, _ = units.train("dru", x, dialbits.Generator(3))
    c, _ = units.train("dru", x, dialbits.Generator(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    g = dialbits.Generator(3)
    first, _ = units.train("dru", x, g)
    second, _ = units.train("dru", x, g)
    assert np.array_equal(first, a) and not np.array_equal(second, a), "a generator is a stream"


def test_the_dru_derivative_is_the_slope_of_its_training_forward():
    # dm/dx of the DRU at its drawn noise is the derivative of its forward at that noise:
    # redrawing the same noise (same seed) at x +- h gives the slope by central differences.
    x = np.random.default_rng(5).normal(0, 1, (16, 4)).astype(np.float64)
    h = 1e-3
    _, d = units.train("dru", x, dialbits.Generator(9))
    up, _ = units.train("dru", x + h, dialbits.Generator(9))
    down, _ = units.train("dru", x - h, dialbits.Generator(9))
    slope = (up.astype(np.float64) - down) / (2 * h)
    # f32 forward: the difference quotient's error is about 1e-7 / 1e-3 relative to O(1) values
    assert np.allclose(slope, d, atol=2e-3), np.abs(slope - d).max()


def test_units_with_a_score_function_say_so():
    assert units.is_pathwise("dru") and units.is_pathwise("continuous")
    assert not units.is_pathwise("reinforce")


torch = pytest.importorskip("torch") if os.environ.get("DISCO_TEST_TORCH") else None


@pytest.mark.skipif(torch is None, reason="set DISCO_TEST_TORCH=1 with torch installed")
@pytest.mark.parametrize("unit", PAPER)
def test_in_a_torch_graph_the_gradient_is_the_units_derivative(unit):
    import dialbits.torch as dt

    x = torch.tensor(logits(), requires_grad=True)
    m = dt.discretize(x, unit, dialbits.Generator(7))
    want = FIXTURE["units"][unit]
    assert bits_of(m.detach().numpy()) == want["train"]
    g = torch.arange(12, dtype=torch.float32).reshape(4, 3)
    (m * g).sum().backward()
    assert np.array_equal(x.grad.numpy(), g.numpy() * as_f32(want["dm_dx"], (4, 3)))
