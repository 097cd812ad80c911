#!/usr/bin/python3
"""PyTorch CPU peer: wall-clock throughput of full PEARL update steps on random in-memory data.

The work of apb's PearlLearner::Update (src/rl/algos/pearl.cc), as oyster's PEARLSoftActorCritic
._take_step does it (katerakelly/oyster rlkit/torch/sac/sac.py; baselines.md §5.1):
  * 30 tasks' RL buffers (2 000 random transitions each) and encoder buffers (400 each); a
    meta-batch of 16 tasks drawn with replacement; per task 256 RL rows and 100 context rows
    (s, a, r), uniform with replacement (torch.randint + gather)
  * encoder (s+a+r) -> 200 -> 200 -> 200 -> 2*5 ReLU; factor variances softplus, clamped >= 1e-7;
    product of Gaussians per task; z = mu + sigma eps (rsample); KL to N(0, I) summed over tasks,
    weight 0.1
  * Q1, Q2 (s+a+z) -> 300 -> 300 -> 300 -> 1; V and target V (s+z) -> 300^3 -> 1; policy
    (s+z) -> 256 -> 256 -> 2*act, tanh-Gaussian, log_std clamped to [-20, 2], log-det correction
    log(1 - a^2 + 1e-6) as rlkit's
  * temperature 1, reward scale 5, gamma 0.99, tau 0.005, Adam 3e-4 everywhere
One update: KL and Q loss backward into Q1, Q2 and the encoder (V and the policy see z
detached), their Adam steps; min Q of fresh reparameterised actions; V loss and step; target V
polyak; policy loss (+1e-3 mean^2 + 1e-3 log_std^2) and step. Each task's rows go through the
shared networks as one stacked batch (16 x 256 rows), as apb does.
Reports updates/s and task-updates/s (= 16 x updates/s).

usage: pearl_update_torch.py [--threads 1 2] [--seconds 5] [--reps 3]
"""
import argparse
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

OBS, ACT, LATENT = 17, 6, 5
TASKS, META_BATCH, BATCH, CONTEXT = 30, 16, 256, 100
GAMMA, TAU, LR, SCALE, KL_LAMBDA, REG = 0.99, 0.005, 3e-4, 5.0, 0.1, 1e-3
WARMUP_SECONDS = 3.0


def mlp(sizes):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class Pearl:
    def __init__(self):
        cdim = OBS + ACT + 1
        self.encoder = mlp([cdim, 200, 200, 200, 2 * LATENT])
        self.q1 = mlp([OBS + ACT + LATENT, 300, 300, 300, 1])
        self.q2 = mlp([OBS + ACT + LATENT, 300, 300, 300, 1])
        self.v = mlp([OBS + LATENT, 300, 300, 300, 1])
        self.v_target = mlp([OBS + LATENT, 300, 300, 300, 1])
        self.v_target.load_state_dict(self.v.state_dict())
        self.policy = mlp([OBS + LATENT, 256, 256, 2 * ACT])
        self.opt_enc = torch.optim.Adam(self.encoder.parameters(), lr=LR)
        self.opt_q1 = torch.optim.Adam(self.q1.parameters(), lr=LR)
        self.opt_q2 = torch.optim.Adam(self.q2.parameters(), lr=LR)
        self.opt_v = torch.optim.Adam(self.v.parameters(), lr=LR)
        self.opt_pi = torch.optim.Adam(self.policy.parameters(), lr=LR)
        g = torch.Generator().manual_seed(1)
        u = lambda *shape: torch.rand(*shape, generator=g) * 2 - 1
        self.obs, self.act, self.rew, self.next_obs = (u(TASKS, 2000, OBS), u(TASKS, 2000, ACT),
                                                       u(TASKS, 2000, 1), u(TASKS, 2000, OBS))
        self.ctx = u(TASKS, 400, cdim)

    def update(self):
        tasks = torch.randint(0, TASKS, (META_BATCH,))
        ci = torch.randint(0, 400, (META_BATCH, CONTEXT))
        bi = torch.randint(0, 2000, (META_BATCH, BATCH))
        context = self.ctx[tasks[:, None], ci]                      # (16, 100, cdim)
        take = lambda x: x[tasks[:, None], bi].reshape(META_BATCH * BATCH, -1)
        obs, act, rew, next_obs = take(self.obs), take(self.act), take(self.rew), take(self.next_obs)
        # posterior: product of Gaussians over each task's context, z reparameterised
        out = self.encoder(context.reshape(META_BATCH * CONTEXT, -1)).reshape(META_BATCH, CONTEXT, -1)
        mu_n, var_n = out[..., :LATENT], torch.clamp(F.softplus(out[..., LATENT:]), min=1e-7)
        var = 1.0 / torch.sum(1.0 / var_n, dim=1)
        mu = var * torch.sum(mu_n / var_n, dim=1)
        z_task = mu + var.sqrt() * torch.randn_like(mu)
        z = z_task.repeat_interleave(BATCH, dim=0)                  # (4096, latent)
        # policy on (s, z detached)
        pout = self.policy(torch.cat([obs, z.detach()], 1))
        mean, log_std = pout[:, :ACT], torch.clamp(pout[:, ACT:], -20.0, 2.0)
        std = log_std.exp()
        u_pre = mean + std * torch.randn_like(mean)
        new_act = torch.tanh(u_pre)
        log_pi = (-0.5 * ((u_pre - mean) / std) ** 2 - log_std - 0.5 * torch.log(torch.tensor(2 * torch.pi))
                  - torch.log(1 - new_act ** 2 + 1e-6)).sum(1, keepdim=True)
        q1 = self.q1(torch.cat([obs, act, z], 1))
        q2 = self.q2(torch.cat([obs, act, z], 1))
        v_pred = self.v(torch.cat([obs, z.detach()], 1))
        with torch.no_grad():
            target_v = self.v_target(torch.cat([next_obs, z], 1))
        self.opt_enc.zero_grad()
        kl = 0.5 * (var + mu ** 2 - 1.0 - var.log()).sum()
        (KL_LAMBDA * kl).backward(retain_graph=True)
        self.opt_q1.zero_grad()
        self.opt_q2.zero_grad()
        q_target = SCALE * rew + GAMMA * target_v
        q_loss = torch.mean((q1 - q_target) ** 2) + torch.mean((q2 - q_target) ** 2)
        q_loss.backward()
        self.opt_q1.step()
        self.opt_q2.step()
        self.opt_enc.step()
        sa = torch.cat([obs, new_act, z.detach()], 1)
        min_q = torch.min(self.q1(sa), self.q2(sa))
        v_loss = torch.mean((v_pred - (min_q - log_pi).detach()) ** 2)
        self.opt_v.zero_grad()
        v_loss.backward()
        self.opt_v.step()
        with torch.no_grad():
            for p, t in zip(self.v.parameters(), self.v_target.parameters()):
                t.mul_(1 - TAU).add_(TAU * p)
        pi_loss = (log_pi - min_q).mean() + REG * (mean ** 2).mean() + REG * (log_std ** 2).mean()
        self.opt_pi.zero_grad()
        pi_loss.backward()
        self.opt_pi.step()
        return q_loss.item()


def measure(threads, seconds):
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    # warm up on a throwaway model, by time: a process's first model ran its first seconds up
    # to 5x slower and never quite caught up with a second one (at 1 thread: 0.8-1.5 updates/s
    # at first, 3.7-4.2 later, the next model 4.6: glibc's allocator settling in)
    w = Pearl()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < WARMUP_SECONDS:
        w.update()
    del w
    p = Pearl()
    for _ in range(3):
        p.update()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        p.update()
        n += 1
    return n / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--reps", type=int, default=3)
    a = ap.parse_args()
    torch.set_num_interop_threads(1)
    print(f"# torch {torch.__version__}", file=sys.stderr)
    for t in a.threads:
        rates = [measure(t, a.seconds) for _ in range(a.reps)]
        med = statistics.median(rates)
        print(f"mode=pearl threads={t} updates_per_s_median={med:.3f} "
              f"task_updates_per_s_median={META_BATCH * med:.2f} "
              f"(runs: {' '.join(f'{r:.3f}' for r in rates)})")


if __name__ == "__main__":
    main()
