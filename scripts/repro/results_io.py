"""Reading finished units back from results/ (only folders whose `done` manifest verifies):
adaptation curves of a method and protocol with their seed groups joined, meta-training
curves, BC returns; and the in-distribution checks of the MAML family and PEARL (not units)."""
import csv
import dataclasses
import glob
import os
import re

import numpy as np

from . import backbones, grid, store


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
    # the test as a curve: steps (points,) of OOD experience before each evaluated return
    # (gradient steps' batches; earlier episodes), returns (points x seeds)
    steps: np.ndarray = None
    returns: np.ndarray = None


def _test_curve(folder):
    """(OOD steps before each point, its return (mean over the OOD tasks), the test's OOD steps
    in all) of one baseline seed:
    apb maml's test-time gradient steps (ood_curve.csv: env_steps already spent), apb meta-dt's
    successive episodes (ood_curve.csv with an episode column, 0 the zero-shot one), apb pearl's
    and apb varibad's consecutive episodes at their last evaluation (adaptation.csv: test_steps
    at each episode's end)."""
    ood = os.path.join(folder, "ood_curve.csv")
    if os.path.exists(ood) and "episode" in read_rows(ood)[0]:
        horizon = int(store.read_unit_json(folder)["test"]["horizon"])
        points = {int(r["episode"]) * horizon: [float(r["return"])] for r in read_rows(ood)}
        total = len(points) * horizon
    elif os.path.exists(ood):
        points = {}
        for r in read_rows(ood):
            points.setdefault(int(r["env_steps"]), []).append(float(r["mean_return"]))
        total = max(points)  # the last gradient step's batches
    else:
        rows = read_rows(os.path.join(folder, "adaptation.csv"))
        final = max(int(r["train_env_steps"]) for r in rows)
        per_episode = {}
        for r in rows:
            if int(r["train_env_steps"]) == final:
                per_episode.setdefault(int(r["episode"]), []).append(r)
        points = {int(rs[0]["test_steps"]) // int(rs[0]["episode"]) * (e - 1):
                  [float(r["return"]) for r in rs] for e, rs in per_episode.items()}
        total = max(int(rs[0]["test_steps"]) for rs in per_episode.values())
    steps = np.array(sorted(points))
    return steps, np.array([np.mean(points[k]) for k in steps]), total


def baseline(results, experiment, method):
    """The finished seeds of one baseline, or None: each seed's test on the OOD task(s) as a
    curve (_test_curve), its first point (`before`: before any test-time gradient step, or the
    first episode) and its last (`after`)."""
    folders = finished(os.path.join(results, experiment, method, "seed*"))
    if not folders:
        return None
    curves = [_test_curve(f) for f in folders]
    steps = curves[0][0]
    for f, (s, _, _) in zip(folders, curves):
        if not np.array_equal(s, steps):
            raise ValueError(f"{f}: its OOD test's steps differ from {folders[0]}'s")
    returns = np.stack([r for _, r, _ in curves], axis=1)
    return BaselineSeeds(returns[0], returns[-1], max(t for _, _, t in curves),
                         [store.read_unit_json(f) for f in folders], steps, returns)


def meta_train_gains(results, experiment, method, window=10):
    """Per finished seed that meta-trained (its meta_train.csv: a unit that tested another's
    policy has none), the family it meta-trained on (its config.toml's), its seed and the mean
    return of the meta-iterations' rollouts before and after the inner step over the first and
    the last `window` iterations (half of them when there are fewer than 2 x window):
    (family, seed, window used, (pre, post) first, (pre, post) last). Each iteration draws
    fresh training tasks, so the levels move and the gain (post - pre) is what an inner step
    does in distribution."""
    out = []
    for folder in finished(os.path.join(results, experiment, method, "seed*")):
        path = os.path.join(folder, "meta_train.csv")
        if not os.path.exists(path):
            continue
        rows = read_rows(path)
        pre = np.array([float(r["pre_return"]) for r in rows])
        post = np.array([float(r["post_return"]) for r in rows])
        w = min(window, len(rows) // 2)
        if w < 1:
            raise ValueError(f"{path}: {len(rows)} meta-iteration(s), fewer than 2")
        config = os.path.join(folder, "config.toml")
        family = grid.load_toml(config, "unit config").get("family")
        if family is None:
            raise ValueError(f"{config}: no meta-training family")
        seed = int(os.path.basename(folder.rstrip("/"))[len("seed"):])
        out.append((family, seed, w, (pre[:w].mean(), post[:w].mean()),
                    (pre[-w:].mean(), post[-w:].mean())))
    return out


def read_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def expert(results, experiment):
    folder = os.path.join(results, experiment, "bc", "expert")
    if not finished(folder):
        return None
    steps, returns = read_curve(folder)
    return Curves(steps, returns, [store.read_unit_json(folder)])


@dataclasses.dataclass
class InDistribution:
    family: str             # the tasks tested on (cheetah-vel, cheetah-dir)
    variant: str            # maml, anil or cavia
    seed: int
    iterations: int | None  # meta-iterations behind the policy; None: not recorded
    params: np.ndarray      # (tasks,) each test task's parameter
    returns: np.ndarray     # (tasks x (K + 1)) mean return after k = 0..K test-time steps


def test_steps_curve(path):
    """apb maml's ood_curve.csv per task: (params (tasks,), mean return after k = 0..K
    test-time steps (tasks x (K + 1)))."""
    rows = read_rows(path)
    steps = sorted({int(r["gradient_steps"]) for r in rows})
    at = [[r for r in rows if int(r["gradient_steps"]) == k] for k in steps]
    params = [[float(r["param"]) for r in a] for a in at]
    if not rows or steps != list(range(len(steps))) or any(p != params[0] for p in params):
        raise ValueError(f"{path}: not the same tasks after every step 0..K")
    return np.array(params[0]), np.array([[float(r["mean_return"]) for r in a] for a in at]).T


def in_distribution(results):
    """The checks `scripts/maml_in_distribution --keep` filed under
    in-distribution/<family>/<variant>/seed<S>/, by family, variant and seed. Their
    meta-iterations: a --cheetah-dir run's own (its command), else those of the grid's unit
    whose policy it tested (that unit's unit.json)."""
    out = []
    for folder in glob.glob(os.path.join(results, "in-distribution", "*", "*", "seed*")):
        seed = re.fullmatch(r"seed(\d+)", os.path.basename(folder))
        if not seed:  # a folder being filed (seedS.tmp)
            continue
        family, variant = folder.split(os.sep)[-3:-1]
        if variant == "pearl":  # scripts/pearl_in_distribution's: pearl_in_distribution
            continue
        params, returns = test_steps_curve(os.path.join(folder, "ood_curve.csv"))
        with open(os.path.join(folder, "command.txt")) as f:
            command = f.read().split("\n")
        if "--iterations" in command:
            iterations = int(command[command.index("--iterations") + 1])
        else:
            unit = os.path.join(results, family, variant, seed.group(0))
            iterations = (store.read_unit_json(unit).get("iterations")
                          if finished(unit) else None)
        out.append(InDistribution(family, variant, int(seed.group(1)), iterations, params,
                                  returns))
    return sorted(out, key=lambda c: (c.family, c.variant, c.seed))


def pearl_test_episodes(folder):
    """The policies scripts/pearl_in_distribution tested (folder/step<N>/adaptation.csv, N the
    policy's meta-training env steps): (env steps (policies,), mean return over the test tasks
    of each test episode (policies x episodes)). Every policy must have met the same tasks."""
    steps, returns, tasks = [], [], None
    for path in glob.glob(os.path.join(folder, "step*", "adaptation.csv")):
        n = re.fullmatch(r"step(\d+)", os.path.basename(os.path.dirname(path)))
        if not n:
            continue
        rows = read_rows(path)
        episodes = sorted({int(r["episode"]) for r in rows})
        by_episode = [[r for r in rows if int(r["episode"]) == e] for e in episodes]
        params = [[float(r["test_param"]) for r in b] for b in by_episode]
        if not rows or episodes != list(range(1, len(episodes) + 1)) or \
                any(p != params[0] for p in params) or tasks not in (None, params[0]):
            raise ValueError(f"{path}: not the same test tasks in every episode and policy")
        tasks = params[0]
        steps.append(int(n.group(1)))
        returns.append([np.mean([float(r["return"]) for r in b]) for b in by_episode])
    if not steps:
        raise ValueError(f"{folder}: no step<N>/adaptation.csv")
    order = np.argsort(steps)
    return np.array(steps)[order], np.array(returns)[order]


def pearl_in_distribution(results):
    """The checks scripts/pearl_in_distribution --keep filed under
    in-distribution/cheetah-vel/pearl/seed<S>/: (seed, env steps, returns) by seed, as
    pearl_test_episodes."""
    out = []
    for folder in glob.glob(os.path.join(results, "in-distribution", "cheetah-vel", "pearl",
                                         "seed*")):
        seed = re.fullmatch(r"seed(\d+)", os.path.basename(folder))
        if seed:  # not a folder being filed (seedS.tmp)
            out.append((int(seed.group(1)), *pearl_test_episodes(folder)))
    return sorted(out, key=lambda c: c[0])
