"""The environments every PettingZoo test runs on: each made with no arguments
(the paper's setup) and configured by keywords."""

import pytest

import disco

ENVS = {
    "matrix": lambda: disco.MatrixGameEnv(),
    "matrix_simple": lambda: disco.MatrixGameEnv(agents=3, numbers=4, bits=2),
    "matrix_bare": lambda: disco.MatrixGameEnv(bits=0),
    "error_correction": lambda: disco.ErrorCorrectionEnv(),
    "error_correction_2_flips": lambda: disco.ErrorCorrectionEnv(bits=4, flip_prob=0.25, flip_bits=2),
    "speaker_listener_v3": lambda: disco.SpeakerListenerEnv(),
    "speaker_listener_v4": lambda: disco.SpeakerListenerEnv(version="v4", bits=2),
    "switch_riddle_3": lambda: disco.SwitchRiddleEnv(),
    "switch_riddle_5": lambda: disco.SwitchRiddleEnv(agents=5, bits=2),
}


@pytest.fixture(params=sorted(ENVS))
def env_fn(request):
    return ENVS[request.param]
