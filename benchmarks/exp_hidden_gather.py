"""The padded forward's hidden passes as dense matrices (prosky's sum path) against per-node gathers.

    python benchmarks/exp_hidden_gather.py [--rounds 40] [--fan-in 4] [--hidden 16]

An experiment, not library code. prosky's sum path (`prosky.neat.batched_population`, under
torch.compile) computes each hidden pass as a broadcast multiply-sum over dense [hidden, hidden] weights
and the output pass over [hidden, outputs], though NEAT's genomes hold few hidden connections. The
alternative gives every node slot `--fan-in` hidden-source slots (an index and a weight each) and
gathers its sources' values, as the general path does. Both run the same random sparse weights
(P = 50 genomes, 1 env each, 11 inputs, 32 outputs, two hidden passes and the output pass, as at
prosky's depth capacity 4) in a compiled `torch.while_loop` of 300 steps whose body is the forward and
an argmax fed back into the inputs (no env physics), with prosky's CPU inductor options and 1 thread.
The two must give the same outputs; prints min and median ms an episode of each, alternating.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=40)
    ap.add_argument("--fan-in", type=int, default=4, help="hidden-source slots a node (the gather form)")
    ap.add_argument("--hidden", type=int, default=16, help="hidden slots (prosky's MIN_HIDDEN is 16)")
    args = ap.parse_args()
    from torch._higher_order_ops.while_loop import while_loop
    from torch._inductor import config as inductor

    from prosky.train.evaluator import CPU_OPTIONS, INDUCTOR_OPTIONS

    torch.set_num_threads(1)
    for key, value in {**INDUCTOR_OPTIONS, **CPU_OPTIONS}.items():
        section, _, name = key.rpartition(".")
        setattr(getattr(inductor, section) if section else inductor, name, value)
    P, E, NI, NO, H, K, T = 50, 1, 11, 32, args.hidden, args.fan_in, 300
    g = torch.Generator().manual_seed(0)
    bias = torch.randn(P, 1, NO + H, generator=g)
    w_in = torch.randn(P, NI, NO + H, generator=g) * 0.1

    def sparse_gather(n_src: int, n_dst: int):  # K sources a target, 0-weight padding
        idx = torch.randint(n_src, (P, 1, n_dst * K), generator=g)
        w = torch.randn(P, 1, n_dst, K, generator=g) * (torch.rand(P, 1, n_dst, K, generator=g) < 0.3)
        dense = torch.zeros(P, n_src, n_dst)
        for p in range(P):
            for t in range(n_dst):
                for k in range(K):
                    dense[p, idx[p, 0, t * K + k], t] += w[p, 0, t, k]
        return idx, w, dense

    ih, wh, w_hh = sparse_gather(H, H)
    io, wo, w_ho = sparse_gather(H, NO)

    def dense(x):
        c = bias + (x[..., :, None] * w_in[:, None]).sum(-2)
        ch, co = c[..., NO:], c[..., :NO]
        h = torch.relu(ch)
        for _ in range(2):
            h = torch.relu(ch + (h[..., :, None] * w_hh[:, None]).sum(-2))
        return torch.relu(co + (h[..., :, None] * w_ho[:, None]).sum(-2))

    def gathered(x):
        c = bias + (x[..., :, None] * w_in[:, None]).sum(-2)
        ch, co = c[..., NO:], c[..., :NO]
        h = torch.relu(ch)
        for _ in range(2):
            h = torch.relu(ch + (h.gather(-1, ih.expand(P, E, H * K)).view(P, E, H, K) * wh).sum(-1))
        return torch.relu(co + (h.gather(-1, io.expand(P, E, NO * K)).view(P, E, NO, K) * wo).sum(-1))

    def episode(forward):
        def run(x):
            def cond(i, x):
                return i < T

            def body(i, x):
                a = forward(x).argmax(-1, keepdim=True).to(x.dtype)
                return i + 1, torch.tanh(x + 1e-3 * a)

            return while_loop(cond, body, (torch.zeros((), dtype=torch.long), x))

        return torch.compile(run, fullgraph=True, dynamic=False)

    x0 = torch.randn(P, E, NI, generator=g)
    forms = {"dense (prosky)": episode(dense), f"gather, fan-in {K}": episode(gathered)}
    ends = [f(x0)[1] for f in forms.values()]  # (compiles)
    assert torch.allclose(*ends, atol=1e-5), "the two forms disagree"
    times: dict[str, list[float]] = {n: [] for n in forms}
    for _ in range(args.rounds):
        for name, f in forms.items():
            t0 = time.perf_counter()
            f(x0)
            times[name].append(1e3 * (time.perf_counter() - t0))
    print("| hidden passes | episode ms, min | median |\n|---|---|---|")
    for name, v in times.items():
        print(f"| {name} | {min(v):.2f} | {statistics.median(v):.2f} |")


if __name__ == "__main__":
    main()
