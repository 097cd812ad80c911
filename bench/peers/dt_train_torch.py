#!/usr/bin/python3
"""PyTorch CPU peer: wall-clock throughput of Meta-DT decision-transformer training steps.

The model and step of apb's nn::DtTrainStep (src/nn/decision_transformer.cc,
src/nn/dt_train_step.cc), written from the same description (baselines.md §7.1, Stage 2):
  * tokens (R, s, a) per step: Linear(1 -> C), Linear([Linear(s -> 16) | z] -> C), Linear(a -> C),
    a learned timestep embedding added to all three, LayerNorm over the 3K tokens;
  * a prompt of k steps with its own Linear layers and timestep table (no z, no LayerNorm),
    prepended; dropout on the embeddings;
  * L pre-LN GPT-2 blocks, one head, explicit causal + key-padding attention (as the
    reference's GPT-2 computes it: matmul, mask, softmax, dropout, matmul), MLP 4C with ReLU,
    dropout on the attention weights and both residual branches; final LayerNorm;
  * the action from each state token through Linear + tanh, MSE over valid steps;
  * AdamW (weight decay 1e-4) with a linear warm-up (LambdaLR), clip_grad_norm_ 0.25.
Random in-memory data, every step valid, the same batch each step. Reports steps/s and
tokens/s (batch x 3 (K + k) tokens per step).

usage: dt_train_torch.py [--threads 1 2] [--batch 128] [--seconds 5] [--reps 3]
"""
import argparse
import math
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

STATE, ACT, Z, K, PROMPT, C, LAYERS, MLP, DROP, MAX_T = 20, 6, 16, 20, 5, 128, 3, 512, 0.1, 200


class Block(nn.Module):
    def __init__(self):
        super().__init__()
        self.ln_1, self.ln_2 = nn.LayerNorm(C), nn.LayerNorm(C)
        self.c_attn, self.attn_proj = nn.Linear(C, 3 * C), nn.Linear(C, C)
        self.c_fc, self.mlp_proj = nn.Linear(C, MLP), nn.Linear(MLP, C)
        self.drop = nn.Dropout(DROP)

    def forward(self, x, bias):  # x [B, T, C]; bias [B, 1, T, T] additive mask
        q, k, v = self.c_attn(self.ln_1(x)).split(C, dim=-1)
        att = q @ k.transpose(-1, -2) / math.sqrt(C) + bias[:, 0]
        att = self.drop(torch.softmax(att, dim=-1))
        x = x + self.drop(self.attn_proj(att @ v))
        return x + self.drop(self.mlp_proj(F.relu(self.c_fc(self.ln_2(x)))))


class MetaDT(nn.Module):
    def __init__(self):
        super().__init__()
        self.embed_timestep, self.prompt_timestep = nn.Embedding(MAX_T, C), nn.Embedding(MAX_T, C)
        self.embed_return, self.prompt_return = nn.Linear(1, C), nn.Linear(1, C)
        self.embed_action, self.prompt_action = nn.Linear(ACT, C), nn.Linear(ACT, C)
        self.state_encoder, self.embed_state = nn.Linear(STATE, Z), nn.Linear(2 * Z, C)
        self.prompt_state = nn.Linear(STATE, C)
        self.embed_ln, self.ln_f = nn.LayerNorm(C), nn.LayerNorm(C)
        self.blocks = nn.ModuleList([Block() for _ in range(LAYERS)])
        self.drop = nn.Dropout(DROP)
        self.predict_action = nn.Linear(C, ACT)

    @staticmethod
    def stack(r, s, a):  # [B, n, C] x 3 -> [B, 3n, C] as (R1, s1, a1, R2, ...)
        return torch.stack((r, s, a), dim=2).reshape(r.shape[0], -1, C)

    def forward(self, rtg, states, z, actions, t, mask, p_rtg, p_states, p_actions, p_t, p_mask):
        te = self.embed_timestep(t)
        s = self.embed_state(torch.cat((self.state_encoder(states), z), -1)) + te
        x = self.embed_ln(self.stack(self.embed_return(rtg) + te, s, self.embed_action(actions) + te))
        pte = self.prompt_timestep(p_t)
        px = self.stack(self.prompt_return(p_rtg) + pte, self.prompt_state(p_states) + pte,
                        self.prompt_action(p_actions) + pte)
        x = self.drop(torch.cat((px, x), 1))
        keys = torch.cat((p_mask, mask), 1).repeat_interleave(3, 1)  # [B, T]
        T = x.shape[1]
        causal = torch.ones(T, T, dtype=torch.bool).tril()
        allowed = causal[None, None] & keys[:, None, None, :].bool()
        bias = torch.zeros(allowed.shape).masked_fill(~allowed, torch.finfo(torch.float32).min)
        for block in self.blocks:
            x = block(x, bias)
        x = self.ln_f(x)[:, 3 * PROMPT:].reshape(x.shape[0], K, 3, C)[:, :, 1]
        return torch.tanh(self.predict_action(x))


class Step:
    def __init__(self, batch, lr=5e-5, warmup=10000):
        self.model = MetaDT()
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=lr, weight_decay=1e-4)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lambda s: min((s + 1) / warmup, 1))
        B = batch
        self.inputs = (torch.randn(B, K, 1), torch.randn(B, K, STATE), torch.randn(B, K, Z),
                       0.5 * torch.tanh(torch.randn(B, K, ACT)), torch.randint(MAX_T, (B, K)),
                       torch.ones(B, K, dtype=torch.long), torch.randn(B, PROMPT, 1),
                       torch.randn(B, PROMPT, STATE), torch.randn(B, PROMPT, ACT),
                       torch.randint(MAX_T, (B, PROMPT)), torch.ones(B, PROMPT, dtype=torch.long))
        self.mask = self.inputs[5]

    def update(self):
        self.model.train()
        pred = self.model(*self.inputs)
        valid = self.mask.reshape(-1) > 0
        loss = F.mse_loss(pred.reshape(-1, ACT)[valid], self.inputs[3].reshape(-1, ACT)[valid])
        self.opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), 0.25)
        self.opt.step()
        self.sched.step()


def bench(make, seconds, reps, warmup):
    step = make()
    for _ in range(warmup):
        step.update()
    t0 = time.perf_counter()
    n = 0
    while time.perf_counter() - t0 < min(1.0, seconds / 4) or n < 2:
        step.update()
        n += 1
    n = max(2, int(seconds / ((time.perf_counter() - t0) / n)))
    rates = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(n):
            step.update()
        rates.append(n / (time.perf_counter() - t0))
    return rates, n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--batch", type=int, nargs="+", default=[128])
    ap.add_argument("--seconds", type=float, default=5.0, help="target seconds per timed rep")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=2)
    args = ap.parse_args()
    torch.manual_seed(0)
    torch.set_num_interop_threads(1)
    cap = torch.backends.cpu.get_cpu_capability() if hasattr(torch.backends, "cpu") else "?"
    print(f"torch {torch.__version__} python {sys.version.split()[0]} capability={cap}", flush=True)
    for th in args.threads:
        torch.set_num_threads(th)
        for b in args.batch:
            rates, n = bench(lambda: Step(b), args.seconds, args.reps, args.warmup)
            med = statistics.median(rates)
            runs = " ".join(f"{x:.3f}" for x in rates)
            tokens = b * 3 * (K + PROMPT)
            params = sum(p.numel() for p in MetaDT().parameters())
            print(f"mode=dt threads={th} batch={b} steps_per_s_median={med:.3f} "
                  f"tokens_per_s_median={med * tokens:.0f} params={params} "
                  f"(runs: {runs}; {n} steps/run)",
                  flush=True)


if __name__ == "__main__":
    main()
