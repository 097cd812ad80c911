#!/usr/bin/python3
"""Sizes inside an APB actor during adaptation, read from a run's checkpoint.h5 (`apb adapt
... --checkpoint-every N`): for every learner, on states of its own replay buffer, the RMS of
g(s), of the backbone output f(g(s)) and its spread over states, of the pre-tanh h(...) and of
the action; the backbone's gain (how much f's output moves per unit move of its input); the
fraction of its ReLU units that are dead on these states; the gradient of the actor loss
-mean Q1(s, pi(s)) (the checkpoint's own critic) with respect to g's and h's weights; Adam's
last step on g's weights (RMS, in units of the learning rate); the RMS action distance that a
parameter perturbation causes (noise |da|: a fresh draw at the run's sigma around the clean
actor; acting |da|: the copy that acts now against the clean actor). The same sizes with
fresh adapters at each --init-scales value, on the same backbone, states and critic.

usage: scripts/probe_adapters.py RUN_DIR/checkpoint.h5 [--rows 512] [--init-scales 0.001,0.1,1]
"""
import argparse
import sys

import h5py
import numpy as np
import torch

torch.set_num_threads(1)


def first(f, *names):
    """The first of `names` the checkpoint holds (the layout moved: `nn/...`, `trainer/...` in
    Td3Trainer checkpoints; `learner/nn/...`, `loop/...` in OffPolicyLoop ones)."""
    for n in names:
        if n in f:
            return n
    return None


def nn_root(f):
    return first(f, "nn", "learner/nn")


def tensors(f, entry, k):
    out = {}
    for name, d in f[f"{nn_root(f)}/{entry}/params"].items():
        out[name] = torch.tensor(np.asarray(d[k]), dtype=torch.float64)
    return out


def mlp(x, p, prefix, layers, relu_masks=None):
    for l in range(layers):
        x = x @ p[f"{prefix}.{l}.weight"].T + p[f"{prefix}.{l}.bias"]
        if l < layers - 1:
            x = torch.relu(x)
            if relu_masks is not None:
                relu_masks.append((x > 0).any(dim=0))
    return x


def forward(s, p, layers, masks=None):
    gs = s @ p["g.weight"].T + p["g.bias"]
    fs = mlp(gs, p, "f", layers, masks)
    pre = fs @ p["h.weight"].T + p["h.bias"]
    return gs, fs, pre, torch.tanh(pre)


def rms(x):
    return float(torch.sqrt(torch.mean(x * x)))


def spread(x):
    """Mean over output dimensions of the std over states: how much the output depends on s."""
    return float(x.std(dim=0).mean())


def gain(x, p, layers, eps=1e-3, probes=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    base = mlp(x, p, "f", layers)
    out = []
    for _ in range(probes):
        u = torch.randn(x.shape, generator=g, dtype=x.dtype)
        u = u / u.norm(dim=1, keepdim=True)
        out.append(((mlp(x + eps * u, p, "f", layers) - base).norm(dim=1) / eps).mean())
    return float(torch.stack(out).mean())


def measure(s, actor, critic, layers, critic_layers):
    p = {k: v.clone().requires_grad_(k[0] in "gh") for k, v in actor.items()}
    masks = []
    gs, fs, pre, a = forward(s, p, layers, masks)
    q = mlp(torch.cat([s, a], dim=1), critic, "q1", critic_layers)
    loss = -q.mean()
    loss.backward()
    dead = float(np.mean([1.0 - m.double().mean().item() for m in masks]))
    return {"|g(s)|": rms(gs), "|f|": rms(fs), "f spread": spread(fs),
            "gain f": gain(gs.detach(), p, layers), "dead": dead, "|pre|": rms(pre),
            "|a|": rms(a), "a spread": spread(a),
            "dL/dWg": rms(p["g.weight"].grad), "dL/dWh": rms(p["h.weight"].grad),
            "|Wg|": rms(p["g.weight"]), "|Wh|": rms(p["h.weight"]), "Q": float(q.mean())}


def fresh(actor, scale, seed):
    g = torch.Generator().manual_seed(seed)
    out = dict(actor)
    for name in ("g", "h"):
        w = actor[f"{name}.weight"]
        out[f"{name}.weight"] = scale * torch.randn(w.shape, generator=g, dtype=w.dtype)
        out[f"{name}.bias"] = torch.zeros_like(actor[f"{name}.bias"])
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("--rows", type=int, default=512)
    ap.add_argument("--init-scales", default="0.001,0.1,1")
    a = ap.parse_args()
    try:
        f = h5py.File(a.checkpoint, "r")
    except OSError as e:
        sys.exit(f"probe_adapters: cannot read {a.checkpoint}: {e}")
    with f:
        root = nn_root(f)
        if root is None:
            sys.exit(f"probe_adapters: {a.checkpoint} holds no networks (not a run checkpoint)")
        learners = f[f"{root}/actor/params/g.weight"].shape[0]
        layers = len([n for n in f[f"{root}/actor/params"] if n.startswith("f.") and
                      n.endswith(".weight")])
        critic_layers = len([n for n in f[f"{root}/critic/params"] if n.startswith("q1.") and
                             n.endswith(".weight")])
        step = int(f[first(f, "trainer/step", "loop/step")][0])
        sigma_name = first(f, "param_noise/sigma", "learner/param_noise_sigma")
        cols = ["|g(s)|", "|f|", "f spread", "gain f", "dead", "|pre|", "|a|", "a spread",
                "dL/dWg", "dL/dWh", "|Wg|", "|Wh|", "Q"]
        print(f"# {a.checkpoint}: step {step}, {learners} learner(s), {a.rows} replay states "
              "each; RMS values; spread = mean over outputs of the std over states")
        print(f"{'learner':<8}{'adapters':<14}" + "".join(f"{c:>10}" for c in cols)
              + f"{'noise |da|':>11}{'acting |da|':>12}{'adam step':>10}")
        for k in range(learners):
            obs = np.asarray(f[f"replay/{k}/obs"])
            rng = np.random.default_rng(k)
            rows = rng.choice(len(obs), size=min(a.rows, len(obs)), replace=False)
            s = torch.tensor(obs[rows], dtype=torch.float64)
            actor, critic = tensors(f, "actor", k), tensors(f, "critic", k)
            acting = tensors(f, "acting", k) if f"{root}/acting" in f else None
            m = measure(s, actor, critic, layers, critic_layers)
            noise = acting_gap = float("nan")
            clean = forward(s, actor, layers)[3]
            if sigma_name:  # the action change a fresh perturbation causes
                sigma = float(f[sigma_name][k])
                g = torch.Generator().manual_seed(200 + k)
                noisy = {n: v + sigma * torch.randn(v.shape, generator=g, dtype=v.dtype)
                         if n[0] in "gh" else v for n, v in actor.items()}
                noise = rms(forward(s, noisy, layers)[3] - clean)
            if acting is not None:  # the copy that acts now, against the clean actor
                acting_gap = rms(forward(s, acting, layers)[3] - clean)
            # Adam's last step on g's weights in units of the learning rate (bias-corrected
            # with the adapters' step counter, as nn::Adam does)
            t = int(f[f"{root}/actor/adam/step/adapters"][0])
            mo = {n: np.asarray(f[f"{root}/actor/adam/{n}/g.weight"][k], dtype=float)
                  for n in ("m", "v")}
            m_hat, v_hat = mo["m"] / (1 - 0.9 ** t), mo["v"] / (1 - 0.999 ** t)
            adam_step = float(np.sqrt(np.mean((m_hat / (np.sqrt(v_hat) + 1e-8)) ** 2)))
            row = lambda tag, r: (f"{k:<8}{tag:<14}" + "".join(f"{r[c]:>10.3g}" for c in cols))
            print(row("trained", m) + f"{noise:>11.3g}{acting_gap:>12.3g}{adam_step:>10.3g}")
            for scale in (float(x) for x in a.init_scales.split(",")):
                print(row(f"fresh {scale:g}", measure(s, fresh(actor, scale, 100 + k), critic,
                                                      layers, critic_layers)))


if __name__ == "__main__":
    main()
