"""DIAL on the Complex Matrix game in PyTorch, with disco's environment and a disco unit in the graph.

The paper's Fig. 7 setup (N = 5 agents, M = 256 numbers, 8-bit messages) with
disco's default configuration of the dial regime (hidden 64, batch 32, Adam
1e-3, gradients clipped to a global norm of 10 per network, epsilon 1 -> 0.05
over 5,000 iterations, the team reward as the Q-target of these one-step
episodes). What comes from disco:

- the game: ``dialbits.vector.MatrixGameBatch`` draws the batch's numbers and
  scores its answers (32 episodes per call, no Python loop over them);
- the unit: ``dialbits.torch.discretize`` runs the unit's training forward in Rust
  (its noise from a seeded ``dialbits.Generator``) and gives PyTorch its
  closed-form derivative for the backward, so the receivers' Q-learning loss
  reaches the senders' C-Net through the unit, as in DIAL.

Everything else (the C-Net and A-Net, initialised as disco initialises them,
epsilon-greedy, the loss, Adam) is plain PyTorch. At the end it evaluates
greedily (the unit in evaluation mode: hard bits) on 1,000 fresh episodes
and prints the mean return (at most N = 5; no communication scores about
2.5). Run:

    python python/examples/dial_matrix_torch.py --unit ste --iterations 20000

``--bench`` prints the training loop's iterations per second (for the docs'
comparison with a pure PyTorch DIAL).
"""

import argparse
import time

import numpy as np
import torch
from torch import nn

import dialbits
import dialbits.torch as dt


def parse():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--unit", default="ste", choices=["dru", "ste", "gs", "st-dru", "st-gs", "continuous"],
                   help="the discretization unit between the C-Net and the receivers")
    p.add_argument("--iterations", type=int, default=20000, help="training iterations (one batch and one Adam step each)")
    p.add_argument("--seed", type=int, default=0, help="seeds the networks, the game and the unit's noise")
    p.add_argument("--agents", type=int, default=5, help="N")
    p.add_argument("--numbers", type=int, default=256, help="M")
    p.add_argument("--bits", type=int, default=8, help="message size")
    p.add_argument("--hidden", type=int, default=64, help="hidden width of both networks")
    p.add_argument("--batch", type=int, default=32, help="episodes per iteration")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam's learning rate")
    p.add_argument("--grad-clip", type=float, default=10.0, help="largest global gradient norm per network (0: no clip)")
    p.add_argument("--eps-start", type=float, default=1.0, help="exploration at the start")
    p.add_argument("--eps-end", type=float, default=0.05, help="exploration after the decay")
    p.add_argument("--eps-decay", type=int, default=5000, help="iterations of the linear decay")
    p.add_argument("--eval-episodes", type=int, default=1000, help="greedy episodes of the final evaluation")
    p.add_argument("--threads", type=int, default=1, help="torch's intra-op threads")
    p.add_argument("--bench", action="store_true", help="print the training loop's iterations per second")
    return p.parse_args()


def first_layer(m, heard, hidden):
    """disco's first layer: one linear map of the concatenated [one-hot number,
    heard messages] with a bias, every weight uniform in +-1/sqrt(m + heard)
    (PyTorch's rule for a linear layer of that fan-in; ``nn.Embedding``'s own
    N(0, 1) would start the logits some 16 times larger than disco's). The
    one-hot part is an embedding lookup, as in disco."""
    bound = 1.0 / (m + heard) ** 0.5
    own = nn.Embedding(m, hidden)
    nn.init.uniform_(own.weight, -bound, bound)
    rest = nn.Linear(heard, hidden, bias=True) if heard else None
    bias = None
    if rest is not None:
        nn.init.uniform_(rest.weight, -bound, bound)
        nn.init.uniform_(rest.bias, -bound, bound)
    else:
        bias = nn.Parameter(torch.empty(hidden).uniform_(-bound, bound))
    return own, rest, bias


class CNet(nn.Module):
    """Number (one-hot) -> hidden (ReLU) -> one logit per bit."""

    def __init__(self, m, hidden, bits):
        super().__init__()
        self.own, _, self.bias = first_layer(m, 0, hidden)
        self.out = nn.Linear(hidden, bits)

    def forward(self, numbers):
        return self.out(torch.relu(self.own(numbers) + self.bias))


class ANet(nn.Module):
    """Own number (one-hot) and the others' messages -> hidden -> hidden -> Q(same), Q(different)."""

    def __init__(self, m, heard, hidden):
        super().__init__()
        self.own, self.heard, _ = first_layer(m, heard, hidden)
        self.body = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 2))

    def forward(self, numbers, heard):
        return self.body(self.own(numbers) + self.heard(heard))


def others(messages):
    """(B, N, bits) -> (B, N, (N - 1) * bits): each agent hears the others, in agent order."""
    b, n, k = messages.shape
    idx = torch.tensor([[j for j in range(n) if j != i] for i in range(n)])
    return messages[:, idx, :].reshape(b, n, (n - 1) * k)


def play(cnet, anet, numbers, unit, gen, training):
    b, n = numbers.shape
    logits = cnet(numbers.reshape(-1)).reshape(b * n, -1)
    m = dt.discretize(logits, unit, gen, training=training) if unit != "continuous" else torch.sigmoid(logits)
    return anet(numbers, others(m.reshape(b, n, -1)))


def main():
    a = parse()
    torch.manual_seed(a.seed)
    torch.set_num_threads(a.threads)
    n = a.agents
    cnet, anet = CNet(a.numbers, a.hidden, a.bits), ANet(a.numbers, (n - 1) * a.bits, a.hidden)
    opt = torch.optim.Adam(list(cnet.parameters()) + list(anet.parameters()), lr=a.lr)
    game = dialbits.vector.MatrixGameBatch(a.batch, n, a.numbers, 0)
    gen = dialbits.Generator(a.seed)
    explore = np.random.default_rng(a.seed)
    numbers = torch.from_numpy(game.reset(a.seed))
    t0 = time.perf_counter()
    for it in range(a.iterations):
        eps = max(a.eps_end, a.eps_start - (a.eps_start - a.eps_end) * it / max(a.eps_decay, 1))
        q = play(cnet, anet, numbers, a.unit, gen, training=True)  # (B, N, 2)
        greedy = q.argmax(-1).numpy()
        random = explore.integers(0, 2, greedy.shape)
        actions = np.where(explore.random(greedy.shape) < eps, random, greedy)
        team = torch.from_numpy(game.answer(actions).sum(axis=1))  # (B,)
        chosen = q.gather(-1, torch.from_numpy(actions)[..., None])[..., 0]
        loss = ((chosen - team[:, None]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        if a.grad_clip > 0:
            nn.utils.clip_grad_norm_(cnet.parameters(), a.grad_clip)
            nn.utils.clip_grad_norm_(anet.parameters(), a.grad_clip)
        opt.step()
        numbers = torch.from_numpy(game.next_episode())
    seconds = time.perf_counter() - t0
    with torch.no_grad():
        test = dialbits.vector.MatrixGameBatch(a.eval_episodes, n, a.numbers, 0)
        nums = torch.from_numpy(test.reset(a.seed + 1_000_003))
        q = play(cnet, anet, nums, a.unit, dialbits.Generator(a.seed + 1), training=False)
        ret = test.answer(q.argmax(-1).numpy()).sum(axis=1).mean()
    print(f"unit {a.unit}, seed {a.seed}, {a.iterations} iterations: final greedy return {ret:.3f} (of {n})")
    if a.bench:
        print(f"training loop: {a.iterations / seconds:.1f} iterations/s over {seconds:.1f} s")


if __name__ == "__main__":
    main()
