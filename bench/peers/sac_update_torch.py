#!/usr/bin/python3
"""PyTorch CPU peer: wall-clock throughput of full SAC update steps on random in-memory data.

SAC with a learned temperature (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
Applications"), the work of apb's SacLearner::Update (src/rl/algos/sac.cc):
  * actor obs -> 256 -> 256 -> 2*act ReLU, output [mean | log_std], log_std clamped to [-20, 2];
    a = tanh(u), u ~ N(mean, std) reparameterised, log pi(a|s) with the tanh log-det
    correction in its stable form 2 (log 2 - u - softplus(-2u))
  * twin critics (obs+act) -> 256 -> 256 -> 1 ReLU and their polyak targets (tau 0.005)
  * learned log alpha (initial 0), target entropy -act_dim, its own Adam
  * gamma 0.99, Adam lr 3e-4 for actor, critics and alpha (torch defaults otherwise)
One update = a critic step (target from a' ~ pi(s') and the target critics), then an actor step
on a fresh reparameterised sample through the just-updated critics (critics frozen), then the
alpha step with that sample's log pi, then polyak on the target critics. Each update samples a
fresh minibatch (torch.randint indices + gather) from an in-memory replay buffer of random data.

Modes
  single         one learner, obs 17 / act 6 (HalfCheetah sizes)
  multi-batched  T independent learners (each with its own actor, twin critics, targets and
                 alpha), their weights stacked and run with torch.baddbmm; minibatch of --batch
                 rows per learner. Losses are summed over learners, so one backward and one Adam
                 step per network serve all T (Adam is per element: the same as T optimisers).
Reports updates/s; multi-batched also task-updates/s = T * updates/s.

usage: sac_update_torch.py [--mode single|multi-batched|all] [--threads 1 2] [--batch 256 512]
                           [--tasks 30] [--seconds 5] [--reps 3]
"""
import argparse
import copy
import math
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

OBS, ACT, GAMMA, TAU, LR = 17, 6, 0.99, 0.005, 3e-4
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
TARGET_ENTROPY = -float(ACT)


class StackedMLP(nn.Module):
    """n independent ReLU MLPs of identical shape; x: [n, B, in] -> [n, B, out]."""

    def __init__(self, n, sizes):
        super().__init__()
        self.W = nn.ParameterList()
        self.b = nn.ParameterList()
        for i in range(len(sizes) - 1):
            bound = 1.0 / sizes[i] ** 0.5  # nn.Linear's default init range
            w = torch.empty(n, sizes[i], sizes[i + 1]).uniform_(-bound, bound)
            self.W.append(nn.Parameter(w))
            self.b.append(nn.Parameter(torch.empty(n, 1, sizes[i + 1]).uniform_(-bound, bound)))

    def forward(self, x):
        last = len(self.W) - 1
        for i, (W, b) in enumerate(zip(self.W, self.b)):
            x = torch.baddbmm(b, x, W)
            if i < last:
                x = F.relu(x)
        return x


def mlp(sizes):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def tanh_gaussian(out):
    """out: [..., 2*ACT] -> action, log pi (summed over action dims, trailing dim 1)."""
    mean, log_std = out[..., :ACT], out[..., ACT:].clamp(LOG_STD_MIN, LOG_STD_MAX)
    std = log_std.exp()
    eps = torch.randn_like(mean)
    u = mean + std * eps
    log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1, keepdim=True)
    log_prob = log_prob - (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1, keepdim=True)
    return torch.tanh(u), log_prob


def polyak(net, targ):
    with torch.no_grad():
        pt = list(targ.parameters())
        torch._foreach_mul_(pt, 1.0 - TAU)
        torch._foreach_add_(pt, list(net.parameters()), alpha=TAU)


def set_requires_grad(module, flag):
    for p in module.parameters():
        p.requires_grad_(flag)


class SacUpdate:
    """T learners (T = 1: plain nn.Linear networks; T > 1: stacked weights and baddbmm)."""

    def __init__(self, T, batch, buf_size=100_000):
        self.T, self.batch, self.N = T, batch, buf_size
        if T == 1:
            self.actor = mlp([OBS, 256, 256, 2 * ACT])
            self.critic = nn.ModuleList([mlp([OBS + ACT, 256, 256, 1]) for _ in range(2)])
        else:
            self.actor = StackedMLP(T, [OBS, 256, 256, 2 * ACT])
            self.critic = StackedMLP(2 * T, [OBS + ACT, 256, 256, 1])  # [0,T): Q1, [T,2T): Q2
        self.critic_t = copy.deepcopy(self.critic)
        set_requires_grad(self.critic_t, False)
        self.log_alpha = torch.zeros(T, 1, 1, requires_grad=True)
        self.aopt = torch.optim.Adam(self.actor.parameters(), lr=LR)
        self.copt = torch.optim.Adam(self.critic.parameters(), lr=LR)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=LR)
        self.s = torch.randn(T, buf_size, OBS)
        self.a = torch.rand(T, buf_size, ACT) * 2 - 1
        self.r = torch.randn(T, buf_size, 1)
        self.s2 = torch.randn(T, buf_size, OBS)
        self.d = (torch.rand(T, buf_size, 1) < 0.01).float()
        self.tix = torch.arange(T).unsqueeze(1)

    def q(self, critic, s, a):  # -> q1, q2: [T, B, 1]
        x = torch.cat([s, a], -1)
        if self.T == 1:
            return critic[0](x), critic[1](x)
        q = critic(x.repeat(2, 1, 1))
        return q[:self.T], q[self.T:]

    def update(self):
        idx = torch.randint(self.N, (self.T, self.batch))
        s, a, r, s2, d = (x[self.tix, idx] for x in (self.s, self.a, self.r, self.s2, self.d))
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            a2, logp2 = tanh_gaussian(self.actor(s2))
            q1t, q2t = self.q(self.critic_t, s2, a2)
            y = r + GAMMA * (1.0 - d) * (torch.min(q1t, q2t) - alpha * logp2)
        q1, q2 = self.q(self.critic, s, a)
        # sum over learners of mse(q1, y) + mse(q2, y)
        closs = ((q1 - y) ** 2).mean(dim=(1, 2)).sum() + ((q2 - y) ** 2).mean(dim=(1, 2)).sum()
        self.copt.zero_grad(set_to_none=True)
        closs.backward()
        self.copt.step()

        set_requires_grad(self.critic, False)
        pa, logp = tanh_gaussian(self.actor(s))
        q1p, q2p = self.q(self.critic, s, pa)
        aloss = (alpha * logp - torch.min(q1p, q2p)).mean(dim=(1, 2)).sum()
        self.aopt.zero_grad(set_to_none=True)
        aloss.backward()
        self.aopt.step()
        set_requires_grad(self.critic, True)

        alpha_loss = -(self.log_alpha * (logp.detach() + TARGET_ENTROPY)).mean(dim=(1, 2)).sum()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        polyak(self.critic, self.critic_t)


def bench(make, seconds, reps, warmup):
    agent = make()
    for _ in range(warmup):
        agent.update()
    t0 = time.perf_counter()  # calibrate the number of updates to ~seconds per rep
    n = 0
    while time.perf_counter() - t0 < min(1.0, seconds / 4) or n < 4:
        agent.update()
        n += 1
    n = max(4, int(seconds / ((time.perf_counter() - t0) / n)))
    rates = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(n):
            agent.update()
        rates.append(n / (time.perf_counter() - t0))
    return rates, n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mode", default="all", choices=["single", "multi-batched", "all"])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--batch", type=int, nargs="+", default=[256, 512])
    ap.add_argument("--tasks", type=int, default=30)
    ap.add_argument("--seconds", type=float, default=5.0, help="target seconds per timed rep")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=20)
    args = ap.parse_args()
    torch.manual_seed(0)
    torch.set_num_interop_threads(1)
    cap = torch.backends.cpu.get_cpu_capability() if hasattr(torch.backends, "cpu") else "?"
    print(f"torch {torch.__version__} python {sys.version.split()[0]} capability={cap}", flush=True)
    modes = ["single", "multi-batched"] if args.mode == "all" else [args.mode]
    for mode in modes:
        T = 1 if mode == "single" else args.tasks
        for th in args.threads:
            torch.set_num_threads(th)
            for b in args.batch:
                rates, n = bench(lambda: SacUpdate(T, b), args.seconds, args.reps, args.warmup)
                med = statistics.median(rates)
                runs = " ".join(f"{x:.1f}" for x in rates)
                if mode == "single":
                    print(f"mode={mode} threads={th} batch={b} updates_per_s_median={med:.1f} "
                          f"(runs: {runs}; {n} updates/run)", flush=True)
                else:
                    print(f"mode={mode} T={T} threads={th} batch={b} "
                          f"updates_per_s_median={med:.2f} task_updates_per_s_median={med * T:.1f} "
                          f"(runs: {runs}; {n} updates/run)", flush=True)


if __name__ == "__main__":
    main()
