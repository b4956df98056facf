"""The batch form is a loop of single environments: copy b of a batch reset
with seed s is the single environment reset with s + b, episode after episode."""

import numpy as np

import dialbits

B, SEED, EPISODES = 4, 100, 3


def test_matrix_batch_is_a_loop_of_single_games():
    rng = np.random.default_rng(0)
    batch = dialbits.vector.MatrixGameBatch(B, 10, 2, 3, 0.5, 1)
    singles = [dialbits.ErrorCorrectionEnv() for _ in range(B)]
    for episode in range(EPISODES):
        numbers = batch.reset(SEED) if episode == 0 else batch.next_episode()
        obs = [env.reset(seed=SEED + b if episode == 0 else None)[0] for b, env in enumerate(singles)]
        for b, o in enumerate(obs):
            assert numbers[b].tolist() == [int(v["number"]) for v in o.values()]
        sent = rng.integers(0, 2, (B, 10, 3)).astype(np.float32)
        heard, sign = batch.transmit(sent)
        answers = rng.integers(0, 2, (B, 10))
        rewards = batch.answer(answers)
        assert (sign == -1).any(), "half the copies are corrupted"
        for b, env in enumerate(singles):
            o, *_ = env.step({a: {"message": sent[b, i].astype(np.int8), "answer": 0} for i, a in enumerate(env.agents)})
            for i, a in enumerate(env.possible_agents):
                assert np.array_equal(o[a]["heard"], heard[b, i].reshape(-1).astype(np.int8))
            _, r, term, *_ = env.step({a: {"message": np.zeros(3, np.int8), "answer": int(answers[b, i])} for i, a in enumerate(env.agents)})
            assert [r[a] for a in env.possible_agents] == rewards[b].tolist()
            assert all(term.values())


def test_matrix_messages_reach_the_others_in_agent_order():
    batch = dialbits.vector.MatrixGameBatch(1, 3, 4, 2)
    batch.reset(0)
    sent = np.array([[[1, 0], [0, 1], [1, 1]]], dtype=np.float32)
    heard, sign = batch.transmit(sent)
    assert heard[0, 0].tolist() == [[0, 1], [1, 1]]
    assert heard[0, 1].tolist() == [[1, 0], [1, 1]]
    assert heard[0, 2].tolist() == [[1, 0], [0, 1]]
    assert (sign == 1).all()


def test_speaker_listener_batch_is_a_loop_of_single_scenarios():
    rng = np.random.default_rng(1)
    batch = dialbits.vector.SpeakerListenerBatch(B, "v4")
    singles = [dialbits.SpeakerListenerEnv(integration="v4") for _ in range(B)]
    for episode in range(EPISODES):
        s, l = batch.reset(SEED) if episode == 0 else batch.next_episode()
        obs = [env.reset(seed=SEED + b if episode == 0 else None)[0] for b, env in enumerate(singles)]
        for t in range(25):
            for b, o in enumerate(obs):
                assert np.array_equal(o["speaker_0"], s[b]) and np.array_equal(o["listener_0"][:8], l[b])
            moves = rng.integers(0, 5, B)
            s, l, r, trunc = batch.step(moves)
            obs = []
            for b, env in enumerate(singles):
                o, rew, _, tr, _ = env.step({"speaker_0": np.zeros(3, np.int8), "listener_0": int(moves[b])})
                assert rew["listener_0"] == r[b] and tr["listener_0"] == trunc[b] == (t == 24)
                obs.append(o)


def test_switch_batch_is_a_loop_of_single_riddles_with_copies_restarted_by_mask():
    rng = np.random.default_rng(2)
    n = 4
    batch = dialbits.vector.SwitchRiddleBatch(B, n, 1)
    singles = [dialbits.SwitchRiddleEnv(agents=n) for _ in range(B)]
    obs, switch = batch.reset(SEED)
    single_obs = [env.reset(seed=SEED + b)[0] for b, env in enumerate(singles)]
    finished = 0
    for day in range(60):
        for b, env in enumerate(singles):
            for i, a in enumerate(env.possible_agents):
                o = single_obs[b][a]
                assert [o["in_room"], o["previous"], o["day"]] == obs[b, i].tolist()
                assert o["switch"].tolist() == switch[b, i].astype(int).tolist()
        acts = (rng.random((B, n)) < 0.15).astype(np.int64)
        msgs = rng.integers(0, 2, (B, n, 1)).astype(np.float32)
        obs, switch, r, done = batch.step(acts, msgs)
        for b, env in enumerate(singles):
            so, rew, term, _, _ = env.step(
                {a: {"action": int(acts[b, i]), "message": msgs[b, i].astype(np.int8)} for i, a in enumerate(env.agents)}
            )
            assert rew["prisoner_0"] == r[b] and term["prisoner_0"] == done[b]
            single_obs[b] = env.reset()[0] if done[b] else so
        if done.any():
            finished += int(done.sum())
            obs, switch = batch.next_episode(done)
    assert finished >= B, "every copy finished at least one episode"


def test_the_switch_passes_the_rooms_message_to_the_next_prisoner_in_the_room():
    batch = dialbits.vector.SwitchRiddleBatch(1, 3, 2)
    obs, switch = batch.reset(5)
    assert (switch == 0).all()
    room = int(np.argmax(obs[0, :, 0]))
    msgs = np.zeros((1, 3, 2), np.float32)
    msgs[0, room] = [1, 0]
    msgs[0, (room + 1) % 3] = [0, 1]  # not in the room: ignored
    obs, switch, _, _ = batch.step(np.zeros((1, 3), np.int64), msgs)
    room = int(np.argmax(obs[0, :, 0]))
    assert switch[0, room].tolist() == [1, 0]
    assert (np.delete(switch[0], room, axis=0) == 0).all(), "only the room's prisoner reads the switch"
