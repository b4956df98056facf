"""The environments every PettingZoo test runs on: each made with no arguments
(the paper's setup) and configured by keywords."""

import pytest

import dialbits

ENVS = {
    "matrix": lambda: dialbits.MatrixGameEnv(),
    "matrix_simple": lambda: dialbits.MatrixGameEnv(agents=3, numbers=4, bits=2),
    "matrix_bare": lambda: dialbits.MatrixGameEnv(bits=0),
    "error_correction": lambda: dialbits.ErrorCorrectionEnv(),
    "error_correction_2_flips": lambda: dialbits.ErrorCorrectionEnv(bits=4, flip_prob=0.25, flip_bits=2),
    "speaker_listener_v3": lambda: dialbits.SpeakerListenerEnv(),
    "speaker_listener_v4": lambda: dialbits.SpeakerListenerEnv(integration="v4", bits=2),
    "switch_riddle_3": lambda: dialbits.SwitchRiddleEnv(),
    "switch_riddle_5": lambda: dialbits.SwitchRiddleEnv(agents=5, bits=2),
}


@pytest.fixture(params=sorted(ENVS))
def env_fn(request):
    return ENVS[request.param]
