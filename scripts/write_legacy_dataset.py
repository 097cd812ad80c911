#!/usr/bin/python3
"""Writes a small apb dataset (docs/datasets.md) with h5py in its default file format: no
metadata checksums, no value CRCs, bools as h5py's enum -- what earlier apb versions and other
D4RL tools wrote. The C++ tests read it to check that such files stay readable, and fuzz it
to check that damage in them never crashes apb.

usage: /usr/bin/python3 scripts/write_legacy_dataset.py FILE
Rows: 12, obs_dim 3, act_dim 2; observations[r, c] = r + c; one terminal at row 4.
"""
import sys

import h5py
import numpy as np

n, ds, da = 12, 3, 2
obs = np.add.outer(np.arange(n), np.arange(ds)).astype(np.float32)
with h5py.File(sys.argv[1], "w") as f:
    f["observations"] = obs
    f["next_observations"] = obs + 1
    f["actions"] = np.full((n, da), 0.25, np.float32)
    f["rewards"] = np.linspace(-1, 1, n).astype(np.float32)
    term = np.zeros(n, bool)
    term[4] = True
    f["terminals"] = term
    f["timeouts"] = np.zeros(n, bool)
    f["episode_starts"] = np.array([0, 5], np.int64)
    for key in list(f.keys()):  # chunked and extendible, as apb writes them
        data = f[key][()]
        del f[key]
        f.create_dataset(key, data=data, chunks=True, maxshape=(None,) + data.shape[1:])
    for key, value in {"format": "apb-dataset", "task_family": "point-reach",
                       "policy_source": "h5py", "code_version": "0.0.9"}.items():
        f.attrs[key] = np.bytes_(value)  # fixed-length, as apb writes strings
    for key, value in {"format_version": 1, "seed": 3, "horizon": 50, "obs_dim": ds,
                       "act_dim": da, "num_transitions": n, "num_episodes": 2,
                       "complete": 1}.items():
        f.attrs[key] = np.int64(value)
    f.attrs["task_param"] = np.float64(0.5)
