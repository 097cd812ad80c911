"""Reading finished units back from results/ (only folders whose `done` manifest verifies):
adaptation curves of a method and protocol with their seed groups joined, meta-training
curves, BC returns."""
import csv
import dataclasses
import glob
import os

import numpy as np

from . import backbones, store


@dataclasses.dataclass
class Curves:
    steps: np.ndarray          # (evals,)
    returns: np.ndarray        # (evals x seeds)
    records: list              # unit.json of every seed group, in seed order

    @property
    def seeds(self):
        return self.returns.shape[1]


def finished(pattern):
    """Finished unit folders matching the glob, sorted by their trailing seed number."""
    def key(p):
        tail = os.path.basename(p.rstrip("/"))
        digits = "".join(c for c in tail if c.isdigit())
        return (int(digits) if digits else 0, p)
    return sorted((p for p in glob.glob(pattern) if os.path.isdir(p) and store.verify(p) is None),
                  key=key)


def read_curve(folder):
    with open(os.path.join(folder, "curve.csv")) as f:
        return backbones.curve_arrays(f.read())


def adaptation(results, experiment, method, protocol):
    """The joined seed groups of one method and protocol, or None if none is finished."""
    folders = finished(os.path.join(results, experiment, f"{method}-{protocol}", "seed*"))
    if not folders:
        return None
    parts = [read_curve(f) for f in folders]
    steps = parts[0][0]
    for f, (s, _) in zip(folders, parts):
        if not np.array_equal(s, steps):
            raise ValueError(f"{f}/curve.csv: evaluation steps differ from {folders[0]}")
    return Curves(steps, np.concatenate([r for _, r in parts], axis=1),
                  [store.read_unit_json(f) for f in folders])


def meta_training(results):
    """{backbone name: Curves over the tasks} of every finished meta-training unit."""
    out = {}
    for folder in finished(os.path.join(results, "meta-train", "*")):
        steps, returns = read_curve(folder)
        out[os.path.basename(folder)] = Curves(steps, returns, [store.read_unit_json(folder)])
    return out


def bc(results, experiment, mode):
    """(per-seed mean return at H_eval (seeds,), per-seed final loss, unit.json) or None."""
    folder = os.path.join(results, experiment, "bc", mode)
    if not finished(folder):
        return None
    per_seed, final_loss = {}, {}
    with open(os.path.join(folder, "returns.csv")) as f:
        for row in csv.DictReader(f):
            per_seed.setdefault(int(row["seed"]), []).append(float(row["return"]))
    with open(os.path.join(folder, "loss.csv")) as f:
        for row in csv.DictReader(f):
            final_loss[int(row["seed"])] = float(row["loss"])  # rows in step order
    seeds = sorted(per_seed)
    return (np.array([np.mean(per_seed[s]) for s in seeds]),
            np.array([final_loss.get(s, np.nan) for s in seeds]), store.read_unit_json(folder))


@dataclasses.dataclass
class BaselineSeeds:
    before: np.ndarray   # (seeds,) OOD return before test-time adaptation (nan: none)
    after: np.ndarray    # (seeds,) OOD return at the end of its test protocol
    ood_steps: int       # environment steps spent on each OOD task by the test (0: none)
    records: list


def baseline(results, experiment, method):
    """The finished seeds of one baseline, or None. apb maml: its test-time curve on the OOD
    task(s) (ood_curve.csv, mean over the OOD tasks at gradient step 0 and at the last);
    apb meta-dt: its test's successive episodes on the OOD task (ood_curve.csv, the zero-shot
    episode and the last prompted one); apb pearl and apb varibad: the last evaluation's
    consecutive episodes on the OOD task(s) (adaptation.csv, mean over the OOD tasks of the
    first episode and of the last)."""
    folders = finished(os.path.join(results, experiment, method, "seed*"))
    if not folders:
        return None
    before, after, ood_steps = [], [], 0
    for folder in folders:
        ood = os.path.join(folder, "ood_curve.csv")
        if os.path.exists(ood) and "episode" in read_rows(ood)[0]:  # apb meta-dt test
            rows = sorted(read_rows(ood), key=lambda r: int(r["episode"]))
            before.append(float(rows[0]["return"]))
            after.append(float(rows[-1]["return"]))
            horizon = store.read_unit_json(folder)["test"]["horizon"]
            ood_steps = max(ood_steps, len(rows) * int(horizon))
        elif os.path.exists(ood):
            rows = read_rows(ood)
            last = max(int(r["gradient_steps"]) for r in rows)
            at = lambda k: [float(r["mean_return"]) for r in rows if int(r["gradient_steps"]) == k]
            before.append(np.mean(at(0)))
            after.append(np.mean(at(last)))
            ood_steps = max(int(r["env_steps"]) for r in rows)
        else:
            rows = read_rows(os.path.join(folder, "adaptation.csv"))
            final = max(int(r["train_env_steps"]) for r in rows)
            rows = [r for r in rows if int(r["train_env_steps"]) == final]
            last = max(int(r["episode"]) for r in rows)
            at = lambda k: [float(r["return"]) for r in rows if int(r["episode"]) == k]
            before.append(np.mean(at(1)))
            after.append(np.mean(at(last)))
            ood_steps = max(int(r["test_steps"]) for r in rows)
    return BaselineSeeds(np.array(before), np.array(after), ood_steps,
                         [store.read_unit_json(f) for f in folders])


def read_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def expert(results, experiment):
    folder = os.path.join(results, experiment, "bc", "expert")
    if not finished(folder):
        return None
    steps, returns = read_curve(folder)
    return Curves(steps, returns, [store.read_unit_json(folder)])
