"""disco's environments as PettingZoo ``ParallelEnv`` s.

Each is a batch of one of :mod:`dialbits.vector` behind PettingZoo's parallel API:
``reset(seed, options) -> (observations, infos)``, ``step(actions) ->
(observations, rewards, terminations, truncations, infos)``, every value a dict
per agent, ``observation_space(agent)`` and ``action_space(agent)`` Gymnasium
spaces (the same objects on every call). Made with no arguments, each is the
paper's setup; keyword arguments configure it.

The messages are part of the environment here, as MPE's communication is in
PettingZoo: an agent's action holds its message, and the receivers observe it
(through the channel) in the next observation. A DIAL trainer that wants the
gradient through the channel keeps the messages in its own graph instead
(``MatrixGameEnv(bits=0)`` is the bare game; see :mod:`dialbits.torch` and
``python/examples/dial_matrix_torch.py``).

Seeds: ``reset(seed=s)`` starts the episode that disco's Rust environment starts
from ``s``; ``reset()`` afterwards starts the next episode of that seed's
stream. A first ``reset()`` without any seed draws one from the operating
system (Gymnasium's convention): pass a seed for a run that repeats.
"""

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _core
from .vector import MatrixGameBatch, SpeakerListenerBatch, SwitchRiddleBatch


def _seed_of(seed):
    if seed is None:
        return int(np.random.SeedSequence().generate_state(2, np.uint64)[0])
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise _core.DiscoError(f"invalid seed = {seed!r}: expected an integer in [0, 2^64) or None")
    return int(seed)


def _bits_of(value, shape, who):
    """An action's message part as a float32 array of 0/1 (a Gymnasium MultiBinary sample)."""
    a = np.asarray(value)
    if a.shape != tuple(shape):
        raise _core.DiscoError(f"invalid message of {who} = an array of shape {a.shape}: expected {tuple(shape)} bits")
    if not np.isin(a, (0, 1)).all():
        raise _core.DiscoError(f"invalid message of {who} = {a.tolist()}: every bit is 0 or 1")
    return a.astype(np.float32)


def _int_of(value, n, who, what):
    a = np.asarray(value)
    if a.shape != () or not np.issubdtype(a.dtype, np.integer) or not 0 <= int(a) < n:
        raise _core.DiscoError(f"invalid {what} of {who} = {value!r}: expected an integer in 0..{n}")
    return int(a)


class _Env(ParallelEnv):
    """What the four environments share: agents, spaces, the checks of an action dict."""

    def __init__(self, agents, observation_spaces, action_spaces, render_mode):
        if render_mode not in self.metadata["render_modes"] and render_mode is not None:
            raise _core.DiscoError(
                f"invalid render_mode = {render_mode!r}: expected None or one of {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        self.possible_agents = list(agents)
        self.agents = []
        self._observation_spaces = dict(observation_spaces)
        self._action_spaces = dict(action_spaces)
        self._seeded = False

    @property
    def observation_spaces(self):
        """Every agent's observation space, by agent (PettingZoo's attribute; a copy)."""
        return dict(self._observation_spaces)

    @property
    def action_spaces(self):
        """Every agent's action space, by agent (PettingZoo's attribute; a copy)."""
        return dict(self._action_spaces)

    def observation_space(self, agent):
        return self._observation_spaces[self._known(agent)]

    def action_space(self, agent):
        return self._action_spaces[self._known(agent)]

    def _known(self, agent):
        if agent not in self._observation_spaces:
            raise _core.DiscoError(f"invalid agent = {agent!r}: expected one of {self.possible_agents}")
        return agent

    def _start(self, seed):
        if seed is not None or not self._seeded:
            self._seeded = True
            return self._batch.reset(_seed_of(seed))
        return self._batch.next_episode()

    def _check_actions(self, actions):
        if not self.agents:
            raise _core.DiscoError("invalid step = after the end: the episode is over, call reset first")
        if not isinstance(actions, dict):
            raise _core.DiscoError(f"invalid actions = a {type(actions).__name__}: expected a dict agent -> action")
        missing = [a for a in self.agents if a not in actions]
        extra = [a for a in actions if a not in self.agents]
        if missing or extra:
            raise _core.DiscoError(
                f"invalid actions = keys {sorted(actions)}: expected one action for each live agent {self.agents}"
                + (f" (missing {missing})" if missing else "")
                + (f" (not live: {extra})" if extra else "")
            )

    def _per_agent(self, value):
        return {a: value for a in self.agents}

    def close(self):
        pass


class MatrixGameEnv(_Env):
    """The Matrix game with its message round (paper section 5.1).

    N agents each get a number in 0..M (all the same with probability 1/2).
    With ``bits > 0`` an episode has two steps: in the first every agent sends
    a message of ``bits`` bits (the ``"message"`` of its action; its
    ``"answer"`` is ignored), which reaches every other agent through the
    channel (each copy corrupted with probability ``flip_prob`` by
    ``flip_bits`` flipped bits); in the second every agent, having observed
    what it heard, answers same (0) or different (1) (its ``"message"`` is
    ignored) and gets reward 1 for a right answer. With ``bits = 0`` the
    episode is the answer alone (the action is the answer).

    Observation (a dict): ``"number"`` (Discrete(M)), and with messages
    ``"heard"`` (MultiBinary((N-1) x bits), the others' messages in agent
    order, each sender's bits together, zeros before the message round) and ``"phase"`` (0 before the
    message round, 1 after). Defaults: the Complex Matrix game of Figs. 7
    and 8 (N = 5, M = 256, 8 bits, a perfect channel).
    """

    metadata = {"name": "dialbits_matrix_game_v0", "render_modes": ["ansi"], "is_parallelizable": True}

    def __init__(self, agents=5, numbers=256, bits=8, flip_prob=0.0, flip_bits=1, render_mode=None):
        self._batch = MatrixGameBatch(1, agents, numbers, bits, flip_prob, flip_bits)
        names = [f"agent_{i}" for i in range(agents)]
        self.n_agents, self.numbers, self.bits = agents, numbers, bits
        self.flip_prob, self.flip_bits = flip_prob, flip_bits
        if bits > 0:
            obs = spaces.Dict(
                {
                    "number": spaces.Discrete(numbers),
                    "heard": spaces.MultiBinary((agents - 1) * bits),
                    "phase": spaces.Discrete(2),
                }
            )
            act = spaces.Dict({"message": spaces.MultiBinary(bits), "answer": spaces.Discrete(2)})
        else:
            obs = spaces.Dict({"number": spaces.Discrete(numbers)})
            act = spaces.Discrete(2)
        super().__init__(names, {a: obs for a in names}, {a: act for a in names}, render_mode)
        self._numbers = None
        self._heard = None
        self._phase = 0
        self._last = ""

    def _observe(self):
        out = {}
        for i, a in enumerate(self.agents):
            o = {"number": np.int64(self._numbers[0, i])}
            if self.bits > 0:
                o["heard"] = self._heard[i].reshape(-1).astype(np.int8)
                o["phase"] = np.int64(self._phase)
            out[a] = o
        return out

    def reset(self, seed=None, options=None):
        self._numbers = self._start(seed)
        self.agents = list(self.possible_agents)
        self._heard = np.zeros((self.n_agents, max(self.n_agents - 1, 0), self.bits), dtype=np.float32)
        self._phase = 0
        self._last = f"numbers {self._numbers[0].tolist()}"
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions):
        self._check_actions(actions)
        n = self.n_agents
        if self.bits > 0 and self._phase == 0:
            sent = np.stack(
                [_bits_of(actions[a]["message"], (self.bits,), a) for a in self.agents]
            )  # (N, bits)
            for a in self.agents:
                _int_of(actions[a]["answer"], 2, a, "answer")
            heard, _ = self._batch.transmit(sent[None])
            self._heard = heard[0]
            self._phase = 1
            self._last = f"numbers {self._numbers[0].tolist()}, messages {sent.astype(int).tolist()}"
            obs = self._observe()
            zero = self._per_agent(0.0)
            return obs, zero, self._per_agent(False), self._per_agent(False), {a: {} for a in self.agents}
        if self.bits > 0:
            for a in self.agents:
                _bits_of(actions[a]["message"], (self.bits,), a)
            answers = [_int_of(actions[a]["answer"], 2, a, "answer") for a in self.agents]
        else:
            answers = [_int_of(actions[a], 2, a, "answer") for a in self.agents]
        rewards = self._batch.answer(np.array([answers], dtype=np.int64))[0]
        obs = self._observe()
        out = (
            obs,
            {a: float(rewards[i]) for i, a in enumerate(self.agents)},
            self._per_agent(True),
            self._per_agent(False),
            {a: {} for a in self.agents},
        )
        self._last += f", answers {answers}, rewards {rewards.tolist()}"
        self.agents = []
        return out

    def render(self):
        if self.render_mode == "ansi":
            return self._last
        return None


class ErrorCorrectionEnv(MatrixGameEnv):
    """The error-correction game of Figs. 10 and 11: the Matrix game with N = 10,
    M = 2, 3 bits, each message copy corrupted with probability 1/2 by one
    flipped bit. Every keyword of :class:`MatrixGameEnv` still applies."""

    metadata = {"name": "dialbits_error_correction_v0", "render_modes": ["ansi"], "is_parallelizable": True}

    def __init__(self, agents=10, numbers=2, bits=3, flip_prob=0.5, flip_bits=1, render_mode=None):
        super().__init__(agents, numbers, bits, flip_prob, flip_bits, render_mode)


class SpeakerListenerEnv(_Env):
    """MPE's speaker-listener scenario (Fig. 9), ``integration`` "v3" (openai MPE,
    PettingZoo <= 1.22: velocity integrated first) or "v4" (PettingZoo >= 1.23,
    mpe2: position first).

    The speaker (``speaker_0``) sees the goal landmark's colour (3 numbers) and
    sends ``bits`` bits (its action, MultiBinary(bits)); the listener
    (``listener_0``) sees its velocity, the three landmarks relative to itself
    and the speaker's last message (8 + bits numbers; zeros at reset), and
    moves (Discrete(5): no-op, -x, +x, -y, +y). Both get minus the squared
    distance of the listener to the goal; episodes are truncated after 25
    steps. Defaults: the paper's 3 bits on v3 physics. ``render_mode =
    "rgb_array"`` draws the scene.
    """

    metadata = {"name": "dialbits_speaker_listener_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, integration="v3", bits=3, render_mode=None):
        if not isinstance(bits, (int, np.integer)) or not 1 <= bits <= 16:
            raise _core.DiscoError(f"invalid bits = {bits!r}: the speaker sends 1 to 16 bits")
        self._batch = SpeakerListenerBatch(1, integration)
        self.integration, self.bits = integration, int(bits)
        names = ["speaker_0", "listener_0"]
        inf = np.float32(np.inf)
        obs = {
            "speaker_0": spaces.Box(-inf, inf, (3,), np.float32),
            "listener_0": spaces.Box(-inf, inf, (8 + self.bits,), np.float32),
        }
        act = {"speaker_0": spaces.MultiBinary(self.bits), "listener_0": spaces.Discrete(5)}
        super().__init__(names, obs, act, render_mode)
        self._message = np.zeros(self.bits, dtype=np.float32)
        self._last = None
        # The global state a centralised critic reads (PettingZoo's MPE
        # convention): every agent's observation, concatenated in agent order.
        self.state_space = spaces.Box(-inf, inf, (3 + 8 + self.bits,), np.float32)

    def state(self):
        """The global state: the speaker's and the listener's observations, concatenated."""
        if self._last is None:
            raise _core.DiscoError("invalid state = before reset: call reset first")
        return np.concatenate([self._last["speaker_0"], self._last["listener_0"]]).astype(np.float32)

    def _observe(self, s, l):
        self._last = {"speaker_0": s[0], "listener_0": np.concatenate([l[0], self._message]).astype(np.float32)}
        return dict(self._last)

    def reset(self, seed=None, options=None):
        s, l = self._start(seed)
        self.agents = list(self.possible_agents)
        self._message = np.zeros(self.bits, dtype=np.float32)
        return self._observe(s, l), {a: {} for a in self.agents}

    def step(self, actions):
        self._check_actions(actions)
        message = _bits_of(actions["speaker_0"], (self.bits,), "speaker_0")
        move = _int_of(actions["listener_0"], 5, "listener_0", "move")
        s, l, r, truncated = self._batch.step(np.array([move], dtype=np.int64))
        self._message = message
        obs = self._observe(s, l)
        reward, end = float(r[0]), bool(truncated[0])
        out = (
            obs,
            self._per_agent(reward),
            self._per_agent(False),
            self._per_agent(end),
            {a: {} for a in self.agents},
        )
        if end:
            self.agents = []
        return out

    def render(self, size=256):
        """The scene as an RGB array (size x size x 3) of the plane's [-1.5, 1.5]^2:
        the landmarks in their colours (the goal ringed in black), the speaker
        grey, the listener a darker grey."""
        if self.render_mode != "rgb_array":
            return None
        pos, goal = self._batch.positions()
        img = np.full((size, size, 3), 255, dtype=np.uint8)
        yy, xx = np.mgrid[0:size, 0:size]
        scale = size / 3.0

        def disc(xy, radius, color):
            cx, cy = (xy[0] + 1.5) * scale, (1.5 - xy[1]) * scale
            img[(xx - cx) ** 2 + (yy - cy) ** 2 <= (radius * scale) ** 2] = color

        colours = [(166, 38, 38), (38, 166, 38), (38, 38, 166)]
        disc(pos[0, 2 + goal[0]], 0.12, (0, 0, 0))
        for k in range(3):
            disc(pos[0, 2 + k], 0.09, colours[k])
        disc(pos[0, 0], 0.075, (160, 160, 160))
        disc(pos[0, 1], 0.075, (64, 64, 64))
        return img


class SwitchRiddleEnv(_Env):
    """DIAL's Switch Riddle (Foerster et al. 2016) with ``agents`` >= 3 prisoners.

    Every day one prisoner, drawn uniformly, is in the interrogation room. Each
    prisoner observes ``"in_room"`` (0/1), its own ``"previous"`` action (0 on
    the first day, 1 None, 2 Tell), the ``"day"`` (0..4n-6) and the
    ``"switch"`` (MultiBinary(bits): the message the last prisoner in the room
    left, visible to the one in the room, zeros to the others). Its action is
    a dict: ``"action"`` 0 (None) or 1 (Tell) and ``"message"`` (the bits it
    leaves in the room); only the room's prisoner's count. A Tell ends the
    episode with +1 for everyone if every prisoner has been in the room, -1
    if not; the last day (4n - 6) ends it with 0. Defaults: 3 prisoners, a
    one-bit switch.
    """

    metadata = {"name": "dialbits_switch_riddle_v0", "render_modes": ["ansi"], "is_parallelizable": True}

    def __init__(self, agents=3, bits=1, render_mode=None):
        self._batch = SwitchRiddleBatch(1, agents, bits)
        self.n_agents, self.bits, self.days = agents, bits, self._batch.days
        names = [f"prisoner_{i}" for i in range(agents)]
        obs = spaces.Dict(
            {
                "in_room": spaces.Discrete(2),
                "previous": spaces.Discrete(3),
                "day": spaces.Discrete(self.days),
                "switch": spaces.MultiBinary(bits),
            }
        )
        act = spaces.Dict({"action": spaces.Discrete(2), "message": spaces.MultiBinary(bits)})
        super().__init__(names, {a: obs for a in names}, {a: act for a in names}, render_mode)
        self._obs = None
        self._switch = None
        self._log = []

    def _observe(self):
        return {
            a: {
                "in_room": np.int64(self._obs[0, i, 0]),
                "previous": np.int64(self._obs[0, i, 1]),
                "day": np.int64(self._obs[0, i, 2]),
                "switch": self._switch[0, i].astype(np.int8),
            }
            for i, a in enumerate(self.agents)
        }

    def reset(self, seed=None, options=None):
        self._obs, self._switch = self._start(seed)
        self.agents = list(self.possible_agents)
        self._log = []
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions):
        self._check_actions(actions)
        acts, msgs = [], []
        for a in self.agents:
            act = actions[a]
            if not isinstance(act, dict) or set(act) != {"action", "message"}:
                raise _core.DiscoError(f"invalid action of {a} = {act!r}: expected a dict with 'action' and 'message'")
            acts.append(_int_of(act["action"], 2, a, "action"))
            msgs.append(_bits_of(act["message"], (self.bits,), a))
        room = int(np.argmax(self._obs[0, :, 0]))
        obs, switch, r, done = self._batch.step(np.array([acts], dtype=np.int64), np.stack(msgs)[None])
        self._log.append(f"day {len(self._log) + 1}: prisoner {room} {'tells' if acts[room] else 'waits'}")
        self._obs, self._switch = obs, switch
        end = bool(done[0])
        out = (
            self._observe(),
            self._per_agent(float(r[0])),
            self._per_agent(end),
            self._per_agent(False),
            {a: {} for a in self.agents},
        )
        if end:
            self.agents = []
        return out

    def render(self):
        if self.render_mode == "ansi":
            return "\n".join(self._log)
        return None
