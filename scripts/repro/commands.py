"""The apb command lines of a unit (arguments after the binary; run with the repository root
as working directory, so paths inside it are written relative to it)."""
import math
import os

from .grid import BASELINES, EPISODE_STEPS, METHODS
from .machine import ROOT


def rel(path):
    r = os.path.relpath(path, ROOT)
    return path if r.startswith("..") else r


def preset_arg(exp):
    bundled = os.path.join(ROOT, "data", "presets", exp.name + ".toml")
    return exp.name if os.path.abspath(exp.preset_path) == bundled else rel(exp.preset_path)


def flag_value(args, flag, default=None):
    return args[args.index(flag) + 1] if flag in args else default


def meta(unit, settings, work):
    return ["meta-train", "--preset", preset_arg(unit.experiment), "--tasks",
            str(settings.meta_tasks), "--seed", str(settings.meta_seed), "--out", rel(work)]


def adapt(unit, settings, work):
    _, flag = METHODS[unit.method]
    mode = [flag, rel(unit.backbone)] if unit.method == "apb" else [flag]
    return ["adapt", *mode, "--preset", preset_arg(unit.experiment), "--seeds",
            str(settings.group_size), "--seed", str(unit.seed), "--explore", unit.protocol,
            "--out", rel(work)]


def expert(unit, settings, work):
    a = unit.experiment.adapt
    return ["td3", "--family", a["family"], "--param", repr(float(a["params"][0])), "--seeds",
            "1", *settings.expert, "--out", rel(work)]


def collect(unit, settings, work):
    return ["collect", "--policy", rel(unit.expert_file), "--learner", "0", "--transitions",
            str(settings.bc_transitions), "--horizon", str(settings.bc_demo_horizon), "--seed",
            "1", "--out", rel(os.path.join(work, "demos.h5"))]


def bc(unit, settings, work, seed):
    backbone = ["--backbone", rel(unit.backbone)] if unit.method == "apb" else []
    return ["bc", "--demos", rel(os.path.join(work, "demos.h5")), "--mode", unit.method,
            *backbone, "--seed", str(seed), "--eval-horizon", str(settings.bc_eval_horizon),
            *settings.bc_extra, "--out", rel(os.path.join(work, f"seed{seed}"))]


def baseline(unit, settings, work, iterations=None):
    """A baseline's run at its preset's budget (or `iterations`, for the calibration)."""
    _, command, _ = BASELINES[unit.method]
    variant = ["--variant", unit.method] if command == "maml" else []
    if not iterations:
        budget = []
    elif command == "varibad":  # an iteration is one meta-episode of rollout_steps
        budget = ["--steps", str(iterations * _preset(unit)["varibad"]["rollout_steps"])]
    else:
        budget = ["--iterations", str(iterations)]
    return [command, *variant, "--preset", rel(unit.preset_file), "--seed", str(unit.seed),
            *budget, "--out", rel(work)]


def baseline_test_only(unit, work, policy):
    """apb maml's OOD test of the meta-trained `policy` (its meta_trained_by unit's)."""
    args = baseline(unit, None, work)
    return args[:-2] + ["--policy", rel(policy)] + args[-2:]


def _preset(unit):
    import tomllib
    with open(unit.preset_file, "rb") as f:
        return tomllib.load(f)


def baseline_iterations(unit):
    """Meta-iterations of a baseline's budget, from its preset: apb maml's steps per
    environment over its two rollouts per iteration; apb varibad's over its one (a
    meta-episode); apb pearl's iterations."""
    preset, command = _preset(unit), BASELINES[unit.method][1]
    if command in ("maml", "varibad"):
        section = preset[unit.method]
        rollouts = 2 if command == "maml" else 1
        return int(section["steps"]) // (rollouts * int(section["rollout_steps"]))
    return int(preset["iterations"])


def training_command(unit, settings, work):
    """The command of a unit that is one apb training run (meta, adapt, expert, baseline)."""
    if unit.kind == "baseline":  # its preset holds its whole budget and schedule
        return baseline(unit, settings, work)
    args = {"meta": meta, "adapt": adapt, "expert": expert}[unit.kind](unit, settings, work)
    return args[:-2] + list(settings.train_extra) + args[-2:]


def planned_steps(unit, settings):
    """Environment steps (per learner) the unit's training run ends at; None for a baseline
    (its last evaluation's step depends on its schedule)."""
    if unit.kind == "baseline":
        return None
    if unit.kind == "meta":
        return int(unit.experiment.meta["steps"])
    if unit.kind == "adapt":
        return int(unit.experiment.adapt["steps"])
    return int(flag_value(list(settings.expert), "--steps"))


def adapt_updates(exp, steps=None):
    """Updates per learner of an adaptation run: block_updates after every full block."""
    a = exp.adapt
    block = int(a["block_episodes"]) * EPISODE_STEPS
    return (int(steps or a["steps"]) // block) * int(a["block_updates"])


def meta_dt_collect(unit, settings, work):
    """Meta-DT's stage 0 at the preset's reduced SAC budget (docs/meta_dt.md)."""
    return ["meta-dt", "collect", "--preset", rel(unit.preset_file), "--reduced",
            *settings.train_extra, "--out", rel(work)]


def meta_dt_stage(unit, settings, stage, data, world_model, out):
    """Stage 1 (world-model) or 2 (train) of a Meta-DT unit's seed on the family's datasets,
    at the preset's reduced budget (docs/meta_dt.md: within one 2-core session)."""
    wm = ["--world-model", rel(world_model)] if stage == "train" else []
    return ["meta-dt", stage, "--preset", rel(unit.preset_file), "--data", rel(data), *wm,
            "--seed", str(unit.seed), "--reduced", *settings.train_extra, "--out", rel(out)]


def meta_dt_test(unit, settings, world_model, policy, out):
    """The test stage on the experiment's OOD task: successive episodes of EPISODE_STEPS."""
    params = unit.experiment.adapt["params"]
    if len(params) != 1:
        raise ValueError(f"{unit.id}: apb meta-dt test runs on one task, the preset has {params}")
    return ["meta-dt", "test", "--preset", rel(unit.preset_file), "--policy", rel(policy),
            "--world-model", rel(world_model), "--family", unit.experiment.adapt["family"],
            "--param", repr(float(params[0])), "--episodes", str(settings.meta_dt_episodes),
            "--horizon", str(EPISODE_STEPS), "--seed", str(unit.seed), "--out", rel(out)]


def meta_dt_budget(unit):
    """(SAC steps per task of stage 0, tasks, transitions per task, world-model updates,
    transformer updates) of a Meta-DT unit's preset at its reduced budgets (stage 0's, and the
    stages' where the preset has one), as apb resolves them."""
    p = _preset(unit)
    c, m = p["collect"], p.get("meta_dt", {})
    tasks = len(c["params"]) if "params" in c else int(c.get("tasks", 45))
    per_task = int(c.get("episodes", 100)) * int(c.get("horizon", 200))
    epochs = float(m.get("reduced_world_model_epochs", 0))
    wm = 0 if epochs > 0 else int(m.get("world_model_updates", 0))
    if wm <= 0:  # the reference's epochs over all tasks' transitions (cmd_meta_dt.cc)
        batch = int(m.get("world_model", {}).get("batch", 128))
        wm = math.ceil((epochs or float(m.get("world_model_epochs", 601))) * tasks * per_task /
                       batch)
    dt = int(m.get("reduced_train_updates", 0)) or int(m.get("train_updates", 200000))
    return (int(c["reduced_sac_steps"]), tasks, per_task, wm, dt)
