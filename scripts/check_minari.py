#!/usr/bin/python3
"""Reads an `apb export --format minari` directory the way Minari's loaders do, with h5py,
json and numpy only (the minari package is not in Debian): every step MinariDataset(DIR/data)
takes in Minari 0.4.3 (metadata in the HDF5 attributes) and in Minari 0.5.3 (metadata in
data/metadata.json), with their type assertions, dataset-id rules and version checks, then
every episode as their get_episodes reads it. Written against those two versions' sources.

usage: /usr/bin/python3 scripts/check_minari.py DIR [EPISODES STEPS]
Exit 0: both loaders accept it; 1: one does not (reason on stderr); 2: usage;
3: h5py/numpy missing (the C++ test then skips with this message).
"""
import json
import os
import re
import sys

try:
    import h5py
    import numpy as np
except ImportError as e:
    print(f"check_minari: cannot import h5py/numpy: {e}", file=sys.stderr)
    sys.exit(3)

# Minari 0.4.3 minari/dataset/minari_dataset.py: (env_name-)(dataset_name)(-v(version)),
# followed by int(version), so the version is required.
ID_04 = re.compile(r"(?:(?P<environment>[\w]+?))?(?:-(?P<dataset>[\w:.-]+?))(?:-v(?P<version>\d+))?$")
# Minari 0.5.3: (namespace/)dataset_name(-v(version)), again int(version).
ID_05 = re.compile(r"^(?:(?P<namespace>[-_\w][-_\w/]*[-_\w]+)\/)?(?:(?P<dataset>[-_\w]+?))"
                   r"(?:-v(?P<version>\d+))?$")
# minari.supported_dataset_versions of Minari 0.5.0 (later 0.5.x add their own versions).
SUPPORTED_05 = {"0.4.0", "0.4.1", "0.4.2", "0.4.3", "0.5.0"}


class Refused(Exception):
    pass


def require(cond, msg):
    if not cond:
        raise Refused(msg)


def parse_id(regex, dataset_id, who):
    m = regex.fullmatch(dataset_id)
    require(m is not None, f"{who}: malformed dataset id {dataset_id!r}")
    require(m.group("version") is not None, f"{who}: dataset id {dataset_id!r} has no -vN")
    int(m.group("version"))


def box(serialized, who, key, per_element_dtype):
    """deserialize_space for a Box: json text -> type, shape, dtype, low, high."""
    require(isinstance(serialized, str), f"{who}: {key} is {type(serialized).__name__}, not str")
    d = json.loads(serialized)
    require(d.get("type") == "Box", f"{who}: {key} is not a Box")
    shape = tuple(d["shape"])
    dtype = np.dtype(d["dtype"])
    low = np.array(d["low"], dtype=dtype if per_element_dtype else None)
    high = np.array(d["high"], dtype=dtype if per_element_dtype else None)
    require(low.shape == shape and high.shape == shape, f"{who}: {key} low/high are not {shape}")
    require(np.all(low <= high), f"{who}: {key} has low > high")
    return shape, dtype, low, high


def check_episodes(path, total, obs_space, act_space, who, version_04):
    steps = 0
    with h5py.File(os.path.join(path, "main_data.hdf5"), "r") as f:
        for i in range(int(total)):
            g = f[f"episode_{i}"]
            require(isinstance(g, h5py.Group), f"{who}: episode_{i} is not a group")
            if version_04:  # 0.4 reads id, total_steps and (optionally) seed from the group
                require(g.attrs.get("id") == i, f"{who}: episode_{i} attribute id")
                require(isinstance(g.attrs.get("total_steps"), np.integer),
                        f"{who}: episode_{i} total_steps is not an integer")
            obs, act = g["observations"][()], g["actions"][()]
            ep = {k: g[k][:] for k in ("rewards", "terminations", "truncations")}
            t = len(ep["rewards"])
            require(obs.shape == (t + 1,) + obs_space[0] and obs.dtype == obs_space[1],
                    f"{who}: episode_{i} observations {obs.shape} {obs.dtype}")
            require(act.shape == (t,) + act_space[0] and act.dtype == act_space[1],
                    f"{who}: episode_{i} actions {act.shape} {act.dtype}")
            require(np.all(act >= act_space[2]) and np.all(act <= act_space[3]),
                    f"{who}: episode_{i} actions outside the action space")
            for k in ("terminations", "truncations"):
                require(ep[k].dtype == np.bool_ and ep[k].shape == (t,),
                        f"{who}: episode_{i} {k} {ep[k].dtype} {ep[k].shape}")
            require(ep["rewards"].shape == (t,) and np.all(np.isfinite(ep["rewards"])),
                    f"{who}: episode_{i} rewards")
            require(ep["terminations"][-1] or ep["truncations"][-1],
                    f"{who}: episode_{i} neither terminates nor is truncated")
            steps += t
    return steps


def check_04(path):
    who = "Minari 0.4.3"
    file_path = os.path.join(path, "main_data.hdf5")
    require(os.path.isdir(path) and os.path.exists(file_path), f"{who}: no {file_path}")
    with h5py.File(file_path, "r") as f:
        attrs = dict(f.attrs)
    for key in ("total_episodes", "total_steps"):
        require(isinstance(attrs.get(key), np.integer), f"{who}: attribute {key} is not an integer")
    for key in ("dataset_id", "minari_version"):
        require(isinstance(attrs.get(key), str),
                f"{who}: attribute {key} is {type(attrs.get(key)).__name__}, not str")
    for key in ("env_spec", "eval_env_spec"):
        require(attrs.get(key) is None or isinstance(attrs[key], str), f"{who}: {key}")
    obs = box(attrs.get("observation_space"), who, "observation_space", False)
    act = box(attrs.get("action_space"), who, "action_space", False)
    try:
        from packaging.specifiers import SpecifierSet
        from packaging.version import Version
        require(Version("0.4.3") in SpecifierSet(attrs["minari_version"]),
                f"{who}: minari_version {attrs['minari_version']!r} excludes 0.4.3")
    except ImportError:
        pass  # the check needs packaging; everything else still runs
    parse_id(ID_04, attrs["dataset_id"], who)
    steps = check_episodes(path, attrs["total_episodes"], obs, act, who, True)
    require(steps == attrs["total_steps"], f"{who}: total_steps {attrs['total_steps']} != {steps}")
    return int(attrs["total_episodes"]), steps


def check_05(path):
    who = "Minari 0.5.3"
    meta_path = os.path.join(path, "metadata.json")
    require(os.path.isdir(path) and os.path.exists(meta_path), f"{who}: no {meta_path}")
    with open(meta_path) as fp:
        meta = json.load(fp)
    obs = box(meta.get("observation_space"), who, "observation_space", True)
    act = box(meta.get("action_space"), who, "action_space", True)
    require(meta.get("data_format") == "hdf5", f"{who}: data_format {meta.get('data_format')!r}")
    require(os.path.exists(os.path.join(path, "main_data.hdf5")), f"{who}: no main_data.hdf5")
    for key in ("total_episodes", "total_steps"):
        require(isinstance(meta.get(key), int), f"{who}: {key} is not an int")
    for key in ("dataset_id", "minari_version"):
        require(isinstance(meta.get(key), str), f"{who}: {key} is not a str")
    require(meta["minari_version"] in SUPPORTED_05,
            f"{who}: minari_version {meta['minari_version']!r} is not a supported dataset version")
    parse_id(ID_05, meta["dataset_id"], who)
    steps = check_episodes(path, meta["total_episodes"], obs, act, who, False)
    require(steps == meta["total_steps"], f"{who}: total_steps {meta['total_steps']} != {steps}")
    return meta["total_episodes"], steps


def main():
    if len(sys.argv) not in (2, 4):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    path = os.path.join(sys.argv[1], "data")
    try:
        results = [check_04(path), check_05(path)]
        if len(sys.argv) == 4:
            want = (int(sys.argv[2]), int(sys.argv[3]))
            require(all(r == want for r in results), f"(episodes, steps) {results}, expected {want}")
    except (Refused, KeyError, ValueError, OSError) as e:
        print(f"check_minari: {sys.argv[1]}: {e}", file=sys.stderr)
        sys.exit(1)
    print(f"check_minari: {sys.argv[1]}: loads as Minari 0.4.3 and 0.5.3 read it "
          f"({results[0][0]} episodes, {results[0][1]} steps)")


main()
