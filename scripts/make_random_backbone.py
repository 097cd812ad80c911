#!/usr/bin/python3
"""A random, untrained backbone file for `apb adapt --backbone` (the random-init
investigation of docs/results.md): a copy of an apb policy file (any policy.h5 or backbone.h5
of the same architecture) whose backbone f is replaced by a fresh random init. With
--init he: weights ~ N(0, 2 / fan_in), biases 0 (He et al. 2015, norm-preserving for ReLU);
with --init fanin: U(±1/sqrt(fan_in)) for weights and biases, the init apb gives
`--random-backbone` (nn/init.cc). HDF5 recomputes the datasets' fletcher32 checksums.

usage: scripts/make_random_backbone.py TEMPLATE.h5 OUT.h5 [--init he|fanin] [--seed 1]
"""
import argparse
import shutil
import sys

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("template")
    ap.add_argument("out")
    ap.add_argument("--init", default="he", choices=["he", "fanin"])
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    shutil.copyfile(a.template, a.out)
    rng = np.random.default_rng(a.seed)
    with h5py.File(a.out, "r+") as f:
        params = f.get("actor/params")
        if params is None:
            sys.exit(f"make_random_backbone: {a.template} has no actor/params (not an apb policy)")
        layers = sorted(n for n in params if n.startswith("f.") and n.endswith(".weight"))
        for name in layers:
            w, b = params[name], params[name.replace(".weight", ".bias")]
            fan_in = w.shape[-1]
            if a.init == "he":
                w[...] = rng.normal(0.0, np.sqrt(2.0 / fan_in), w.shape).astype(np.float32)
                b[...] = np.zeros(b.shape, np.float32)
            else:
                bound = 1.0 / np.sqrt(fan_in)
                w[...] = rng.uniform(-bound, bound, w.shape).astype(np.float32)
                b[...] = rng.uniform(-bound, bound, b.shape).astype(np.float32)
    print(f"wrote {a.out}: {len(layers)} backbone layers, {a.init} init, seed {a.seed}")


if __name__ == "__main__":
    main()
