"""Environment steps per second: disco's speaker-listener against PettingZoo's own MPE one, paired.

Three ways of stepping the same scenario with uniformly random actions (the
same random numbers, drawn before the clock starts), episodes restarted when
they are truncated after 25 steps:

- ``pettingzoo``: ``pettingzoo.mpe.simple_speaker_listener_v4.parallel_env``
  (discrete actions), one environment, the loop in Python;
- ``disco``: ``dialbits.SpeakerListenerEnv(integration="v4")``, the same
  ``ParallelEnv`` API, one environment, the loop in Python;
- ``disco-batch``: ``dialbits.vector.SpeakerListenerBatch(B, "v4")``, B copies per
  call, counted as B environment steps.

They run in alternating rounds (``--pairs`` of them) in this one process, so
a clock that drifts touches each alike; the ratios to PettingZoo are the
numbers to report (per round, then their median and range). Pin the process
to a core for steadier figures:

    taskset -c 1 python python/examples/bench_speaker_listener.py --pairs 3
"""

import argparse
import time

import numpy as np

import dialbits
from dialbits.vector import SpeakerListenerBatch


def parse():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000, help="environment steps per round of each single-environment form")
    p.add_argument("--copies", type=int, default=256, help="B, the batch form's copies")
    p.add_argument("--batch-calls", type=int, default=2000, help="batch steps per round (each B environment steps)")
    p.add_argument("--pairs", type=int, default=3, help="alternating rounds")
    p.add_argument("--seed", type=int, default=0, help="seeds the environments and the random actions")
    return p.parse_args()


def run_parallel_env(env, steps, moves, messages, seed):
    """Steps a ParallelEnv `steps` times; returns the seconds taken."""
    env.reset(seed=seed)
    start = time.perf_counter()
    for t in range(steps):
        _, _, _, trunc, _ = env.step({"speaker_0": messages[t], "listener_0": int(moves[t])})
        if trunc["listener_0"]:
            env.reset()
    return time.perf_counter() - start


def run_batch(batch, calls, moves, seed):
    batch.reset(seed)
    start = time.perf_counter()
    for t in range(calls):
        _, _, _, trunc = batch.step(moves[t])
        if trunc[0]:
            batch.next_episode(trunc)
    return time.perf_counter() - start


def main():
    args = parse()
    if min(args.steps, args.copies, args.batch_calls, args.pairs) < 1:
        raise SystemExit("--steps, --copies, --batch-calls and --pairs must be at least 1")
    from pettingzoo.mpe import simple_speaker_listener_v4
    import pettingzoo

    rng = np.random.default_rng(args.seed)
    moves = rng.integers(0, 5, size=args.steps)
    # PettingZoo's discrete speaker picks one of three messages; disco's sends
    # three bits: the same information per step, drawn alike.
    words = rng.integers(0, 3, size=args.steps)
    bits = np.eye(3, dtype=np.int8)[words]
    batch_moves = rng.integers(0, 5, size=(args.batch_calls, args.copies))

    pz = simple_speaker_listener_v4.parallel_env(continuous_actions=False, max_cycles=25)
    ours = dialbits.SpeakerListenerEnv(integration="v4")
    batch = SpeakerListenerBatch(args.copies, "v4")
    print(f"pettingzoo {pettingzoo.__version__}; {args.steps} steps per round, batch B = {args.copies} x {args.batch_calls} calls")
    print("| round | pettingzoo steps/s | disco steps/s | disco-batch steps/s | disco / pettingzoo | disco-batch / pettingzoo |")
    print("|---|---|---|---|---|---|")
    single, batched = [], []
    for r in range(args.pairs):
        t_pz = run_parallel_env(pz, args.steps, moves, words, args.seed)
        t_ours = run_parallel_env(ours, args.steps, moves, bits, args.seed)
        t_batch = run_batch(batch, args.batch_calls, batch_moves, args.seed)
        pz_rate = args.steps / t_pz
        ours_rate = args.steps / t_ours
        batch_rate = args.batch_calls * args.copies / t_batch
        single.append(ours_rate / pz_rate)
        batched.append(batch_rate / pz_rate)
        print(f"| {r + 1} | {pz_rate:,.0f} | {ours_rate:,.0f} | {batch_rate:,.0f} | {single[-1]:.2f} | {batched[-1]:.1f} |")
    print(
        f"ratio to pettingzoo: disco {np.median(single):.2f} ({min(single):.2f}-{max(single):.2f}), "
        f"disco-batch {np.median(batched):.1f} ({min(batched):.1f}-{max(batched):.1f})"
    )


if __name__ == "__main__":
    main()
