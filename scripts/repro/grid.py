"""The reproduction grid (apb.md §4-§8): every unit of work, in the fixed order in which
`scripts/reproduce run` does them, with the apb command line of each.

Units: one meta-training run per meta-training family (its backbone serves every experiment
whose preset has the same [meta_train] section: cheetah-vel and cheetah-dir); per experiment,
method (APB, APB random init, TD3 from scratch) and exploration protocol, one unit per seed
group (`--seed G --seeds GROUP_SIZE`, independent streams per group); per experiment the BC
expert (standard TD3 on the OOD task), APB-BC and the full model; per experiment and Figure 5
baseline that has a preset (data/presets/<command>/<experiment><suffix>.toml) one unit per seed
(an apb maml or apb pearl unit whose meta-training, seed included, is an earlier experiment's
tests that unit's policy instead of meta-training again: cheetah-dir's tests cheetah-vel's);
per Meta-DT training family (like a backbone, named after the first experiment with that
[meta_train]) the stage-0 datasets, and per experiment and seed Meta-DT's stages 1, 2 and its
test on the experiment's OOD task; a slot per experiment for the baselines the grid cannot run
there yet.
"""
import dataclasses
import os
import tomllib

from .machine import ROOT, ReproError

METHODS = {  # name -> (label, apb adapt flag)
    "apb": ("APB", "--backbone"),
    "random": ("APB (random init)", "--random-backbone"),
    "scratch": ("TD3 from scratch", "--scratch"),
}
PROTOCOLS = ("param", "action")
BASELINES = {  # name -> (label, apb command, preset file suffix)
    "maml": ("MAML-TRPO", "maml", ""),
    "anil": ("ANIL", "maml", ""),
    "cavia": ("CAVIA", "maml", ""),
    "pearl": ("PEARL", "pearl", "-reduced"),
    "varibad": ("VariBAD", "varibad", "-ood"),
}
META_DT = "Meta-DT"
# the Meta-DT training families that are units: data/presets/meta_dt/<family>.toml, its datasets
# and models serving every experiment of that [meta_train] (cheetah-vel: cheetah-vel, cheetah-dir)
META_DT_FAMILIES = ("cheetah-vel", "ant-goal", "ant-dir", "hopper-rand-params",
                    "walker-rand-params", "test-cheetah-vel")
EPISODE_STEPS = 200  # every family's horizon (apb.md §6)


@dataclasses.dataclass
class Settings:
    """The grid-wide budgets that the presets do not hold."""
    seeds: int = 10                 # per method and protocol (apb.md §8)
    group_size: int = 5             # learners per adaptation unit
    meta_tasks: int = 30
    meta_seed: int = 1
    expert: tuple = ("--steps", "60000", "--start-steps", "10000", "--eval-every", "5000",
                     "--eval-episodes", "5", "--seed", "7")
    bc_transitions: int = 100000
    bc_demo_horizon: int = 100
    bc_eval_horizon: int = 200
    bc_seeds: int = 10
    bc_extra: tuple = ("--updates", "5000")  # 100 passes over the demonstrations (choice)
    baseline_seeds: int = 3         # per baseline (issue 16-20: at least 3 at reduced budgets)
    meta_dt_episodes: int = 5       # Meta-DT's test: successive episodes on the OOD task (the
                                    # reference's 5 per evaluation)
    train_extra: tuple = ()         # flags added to every training run (meta, adapt, expert)


@dataclasses.dataclass
class Experiment:
    name: str
    preset_path: str
    preset: dict
    robot: str

    @property
    def adapt(self):
        return self.preset["adapt"]

    @property
    def meta(self):
        return self.preset["meta_train"]


@dataclasses.dataclass
class Unit:
    id: str                         # also its folder under results/ and the work dir
    kind: str                       # meta | adapt | expert | bc | baseline | meta-dt-data |
                                    # meta-dt | slot
    experiment: Experiment
    deps: list
    method: str = ""                # adapt: apb|random|scratch; bc: apb|full
    protocol: str = ""
    seed: int = 0
    backbone: str = ""              # data/backbones/NAME.h5 this unit writes or reads
    expert_file: str = ""
    preset_file: str = ""           # baseline, meta-dt(-data): its own preset
    family: str = ""                # meta-dt(-data): the training family of its datasets
    meta_trained_by: str = ""       # baseline: the unit whose meta-trained policy it tests
    detail: str = ""                # slot: what is not in the grid for its experiment


def baseline_preset(method, experiment):
    """data/presets/<command>/<experiment><suffix>.toml of a baseline, or None."""
    _, command, suffix = BASELINES[method]
    path = os.path.join(ROOT, "data", "presets", command, experiment + suffix + ".toml")
    return path if os.path.exists(path) else None


def meta_dt_preset(family):
    """data/presets/meta_dt/<family>.toml of a Meta-DT training family in the grid, or None."""
    path = os.path.join(ROOT, "data", "presets", "meta_dt", family + ".toml")
    return path if family in META_DT_FAMILIES and os.path.exists(path) else None


# the preset keys of a baseline's test, which `apb <command> --policy` may change
TEST_KEYS = {"maml": ("test",), "pearl": ("test_family", "test_params", "eval_episodes")}


def meta_training_key(method, preset, seed):
    """What decides an apb maml or apb pearl unit's meta-trained policy (its preset's keys, in
    apb maml's [variant] section, less the test's; the seed), comparable between experiments;
    None for the other baselines."""
    command = BASELINES[method][1]
    if command not in TEST_KEYS or preset is None:
        return None
    table = load_toml(preset)
    section = table[method] if command == "maml" else table
    kept = {k: v for k, v in section.items() if k not in TEST_KEYS[command]}
    return (method, repr(sorted(kept.items())), seed)


def load_toml(path, what="preset"):
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ReproError(f"{what} {path}: {e}")


def left_out(experiments, exp):
    """What of Figure 5 the grid does not run on `exp` ("" if nothing), by name and reason."""
    out = [f"{label} (no data/presets/{command}/{exp.name}{suffix}.toml)"
           for m, (label, command, suffix) in BASELINES.items() if not baseline_preset(m, exp.name)]
    family = backbone_name(experiments, exp)
    if not meta_dt_preset(family):
        out.append(f"{META_DT} (the training family {family} is not among the grid's Meta-DT "
                   "families)")
    return "; ".join(out)


def load_preset(path):
    preset = load_toml(path)
    for section in ("meta_train", "adapt"):
        if section not in preset:
            raise ReproError(f"preset {path}: no [{section}] section")
    return preset


def preset_path(name):
    return name if name.endswith(".toml") else os.path.join(ROOT, "data", "presets", name + ".toml")


PAPER = ["cheetah-vel", "cheetah-dir", "ant-goal", "ant-dir", "hopper-rand-params",
         "walker-rand-params"]
ROBOTS = {"cheetah-vel": "cheetah", "cheetah-dir": "cheetah", "ant-goal": "ant",
          "ant-dir": "ant", "hopper-rand-params": "hopper", "walker-rand-params": "walker"}


def paper_grid():
    return [(name, preset_path(name)) for name in PAPER], Settings()


def test_grid():
    """Two tiny experiments sharing one backbone, for the end-to-end test (seconds per unit)."""
    s = Settings(seeds=4, group_size=2, meta_tasks=3, baseline_seeds=1, meta_dt_episodes=3,
                 expert=("--steps", "600", "--start-steps", "200", "--eval-every", "300",
                         "--eval-episodes", "1", "--seed", "7", "--batch", "32"),
                 bc_transitions=400, bc_seeds=2,
                 bc_extra=("--updates", "20", "--batch", "64", "--eval-episodes", "1"),
                 train_extra=("--checkpoint-every", "200"))
    return [(n, preset_path(n)) for n in ("test-cheetah-vel", "test-cheetah-dir")], s


def backbone_name(experiments, exp):
    """The backbone of `exp`: named after the first experiment with the same [meta_train]."""
    for other in experiments:
        if other.meta == exp.meta:
            return other.name
    raise AssertionError


def build(kind="paper", backbones_dir=None):
    """The grid's units in their fixed order."""
    specs, settings = paper_grid() if kind == "paper" else test_grid()
    experiments = []
    for name, path in specs:
        preset = load_preset(path)
        family = preset["adapt"]["family"]
        experiments.append(Experiment(name, path, preset, ROBOTS.get(family, family)))
    backbones_dir = backbones_dir or os.path.join(ROOT, "data", "backbones")
    units, meta_done, data_done, meta_trained = [], {}, {}, {}

    def meta_unit(exp):
        name = backbone_name(experiments, exp)
        if name not in meta_done:
            u = Unit(f"meta-train/{name}", "meta", exp, [],
                     backbone=os.path.join(backbones_dir, name + ".h5"))
            meta_done[name] = u
            units.append(u)
        return meta_done[name]

    def adapt_units(exp):
        meta = meta_unit(exp)
        groups = range(1, settings.seeds // settings.group_size + 1)
        for g in groups:
            for protocol in PROTOCOLS:
                for method in METHODS:
                    units.append(Unit(f"{exp.name}/{method}-{protocol}/seed{g}", "adapt", exp,
                                      [meta.id] if method == "apb" else [], method, protocol,
                                      g, backbone=meta.backbone))

    def bc_units(exp):
        meta = meta_unit(exp)
        expert_file = os.path.join(backbones_dir, "experts", exp.name + ".h5")
        expert = Unit(f"{exp.name}/bc/expert", "expert", exp, [], expert_file=expert_file)
        units.append(expert)
        for mode in ("apb", "full"):
            deps = [expert.id] + ([meta.id] if mode == "apb" else [])
            units.append(Unit(f"{exp.name}/bc/{mode}", "bc", exp, deps, mode,
                              backbone=meta.backbone, expert_file=expert_file))

    def baseline_units(exp):
        for method in BASELINES:
            preset = baseline_preset(method, exp.name)
            for seed in range(1, settings.baseline_seeds + 1 if preset else 1):
                unit = Unit(f"{exp.name}/{method}/seed{seed}", "baseline", exp, [], method,
                            seed=seed, preset_file=preset)
                key = meta_training_key(method, preset, seed)
                if key in meta_trained:
                    unit.meta_trained_by = meta_trained[key]
                    unit.deps = [meta_trained[key]]
                elif key is not None:
                    meta_trained[key] = unit.id
                units.append(unit)
        family = backbone_name(experiments, exp)
        preset = meta_dt_preset(family)
        if preset and family not in data_done:
            data_done[family] = Unit(f"meta-dt-data/{family}", "meta-dt-data", exp, [],
                                     preset_file=preset, family=family)
            units.append(data_done[family])
        for seed in range(1, settings.baseline_seeds + 1 if preset else 1):
            units.append(Unit(f"{exp.name}/meta-dt/seed{seed}", "meta-dt", exp,
                              [data_done[family].id], "meta-dt", seed=seed, preset_file=preset,
                              family=family))
        missing = left_out(experiments, exp)
        if missing:
            units.append(Unit(f"{exp.name}/baselines", "slot", exp, [], detail=missing))

    # cheetah first: one meta-training, both adaptation experiments, BC and the baselines on
    # both; then every other experiment in turn
    first = [e for e in experiments if backbone_name(experiments, e) == experiments[0].name]
    for stage in (adapt_units, bc_units, baseline_units):
        for exp in first:
            stage(exp)
    for exp in experiments:
        if exp not in first:
            for stage in (adapt_units, bc_units, baseline_units):
                stage(exp)
    return experiments, settings, units
