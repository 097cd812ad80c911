"""Backbones and BC experts under data/backbones/ with their provenance as HDF5 attributes on
"/" (prefix `provenance_`): the command, commit, steps, tasks, seed, preset name and the
preset's [meta_train] section as text, the resolved config, the meta-training curve, CPU,
kernel and wall time. `apb adapt --backbone` reads the file as before (it ignores attributes
it does not know). A backbone whose provenance does not match an experiment's preset is
refused by name (`check`)."""
import csv
import io
import os
import re
import tomllib

import h5py
import numpy as np

from .machine import ReproError

PREFIX = "provenance_"


def section_text(path, section):
    """The raw text of `[section]` and its subtables `[section.*]` in a TOML file."""
    out, inside = [], False
    with open(path) as f:
        for line in f:
            header = re.match(r"\s*\[([^\]]+)\]", line)
            if header:
                name = header.group(1).strip()
                inside = name == section or name.startswith(section + ".")
            if inside:
                out.append(line)
    if not out:
        raise ReproError(f"preset {path}: no [{section}] section")
    return "".join(out).strip() + "\n"


def curve_arrays(curve_csv_text):
    """(steps (E,), returns (E x learners)) from an apb curve.csv."""
    rows = list(csv.DictReader(io.StringIO(curve_csv_text)))
    if not rows:
        raise ReproError("curve.csv holds no evaluation")
    steps = sorted({int(r["step"]) for r in rows})
    learners = sorted({int(r["learner"]) for r in rows})
    returns = np.full((len(steps), len(learners)), np.nan)
    for r in rows:
        returns[steps.index(int(r["step"])), int(r["learner"])] = float(r["return"])
    if np.isnan(returns).any():
        raise ReproError("curve.csv: some learner lacks an evaluation at some step")
    return np.array(steps, dtype=np.int64), returns


def write(src, dst, provenance):
    """Copies the apb policy file `src` to `dst` (atomically) with the provenance attributes."""
    os.makedirs(os.path.dirname(dst), exist_ok=True)
    tmp = dst + ".tmp"
    with open(src, "rb") as f, open(tmp, "wb") as g:
        g.write(f.read())
    with h5py.File(tmp, "r+") as f:
        for key, value in provenance.items():
            if isinstance(value, str):
                # a fixed-length string, the kind apb's own attribute reader reads
                f.attrs[PREFIX + key] = np.bytes_(value.encode())
            else:
                f.attrs[PREFIX + key] = value
    os.replace(tmp, dst)


def read(path):
    """The provenance attributes of `path` (without the prefix); {} if it has none."""
    with h5py.File(path, "r") as f:
        out = {}
        for key, value in f.attrs.items():
            if key.startswith(PREFIX):
                out[key[len(PREFIX):]] = value.decode() if isinstance(value, bytes) else value
        return out


def check(path, exp, settings):
    """None if the backbone `path` was meta-trained as experiment `exp`'s preset and the grid
    say, else the reason it is refused (naming the file, the preset and the keys)."""
    rel = os.path.relpath(path)
    if not os.path.exists(path):
        return f"{rel} does not exist"
    try:
        p = read(path)
    except OSError as e:
        return f"{rel}: cannot read it as HDF5 ({e})"
    if "meta_train" not in p:
        return f"{rel} has no provenance (not written by scripts/reproduce); refused"
    stored = tomllib.loads(p["meta_train"]).get("meta_train", {})
    wanted = exp.meta
    diffs = [f"{k} = {stored.get(k)!r} in the backbone, {wanted.get(k)!r} in the preset"
             for k in sorted(set(stored) | set(wanted)) if stored.get(k) != wanted.get(k)]
    for key, value in (("tasks", settings.meta_tasks), ("seed", settings.meta_seed),
                       ("steps", wanted.get("steps"))):
        if value is not None and int(p.get(key, -1)) != int(value):
            diffs.append(f"{key} = {p.get(key)} in the backbone, {value} in the grid")
    if diffs:
        return (f"{rel} (meta-trained for preset '{p.get('preset')}') does not match preset "
                f"'{exp.name}' ({os.path.relpath(exp.preset_path)}): " + "; ".join(diffs))
    return None
