"""Finished units on disk. A unit's folder under results/ is written whole into a temporary
sibling folder, with a `done` manifest (sha256sum format: every other file's checksum) written
last, and renamed into place: a folder without a manifest whose checksums match is never a
finished unit. `classify` tells done / partial / missing / stale from the files alone."""
import dataclasses
import json
import os
import re
import shutil

import h5py

from .machine import ReproError, sha256

MANIFEST = "done"
UNIT_JSON = "unit.json"


@dataclasses.dataclass
class State:
    state: str          # done | partial | missing | stale | blocked | not implemented |
                        # datasets gone (a Meta-DT data unit whose work dir lost its datasets)
    detail: str = ""
    progress: float = 0.0  # fraction of a partial unit already done (for the estimate)
    stages: dict = dataclasses.field(default_factory=dict)  # meta-dt: {stage: fraction done}
    full_run: bool = False  # a unit meant to test another's policy that must meta-train itself


def verify(folder):
    """None if `folder` holds a valid manifest and every file it lists, else why not."""
    path = os.path.join(folder, MANIFEST)
    if not os.path.exists(path):
        return "no 'done' manifest (the unit did not finish)"
    listed = set()
    with open(path) as f:
        for n, line in enumerate(f, 1):
            digest, _, name = line.rstrip("\n").partition("  ")
            if not name or len(digest) != 64:
                return f"{MANIFEST} line {n} is not '<sha256>  <file>'"
            file = os.path.join(folder, name)
            if not os.path.exists(file):
                return f"{name} is listed in '{MANIFEST}' but missing"
            if sha256(file) != digest:
                return f"{name} does not match its checksum in '{MANIFEST}'"
            listed.add(name)
    extra = set(os.listdir(folder)) - listed - {MANIFEST}
    if extra:
        return f"files not in '{MANIFEST}': {', '.join(sorted(extra))}"
    if UNIT_JSON not in listed:
        return f"no {UNIT_JSON}"
    return None


def read_unit_json(folder):
    with open(os.path.join(folder, UNIT_JSON)) as f:
        return json.load(f)


def write_unit(folder, files, replace=False):
    """Writes `files` ({name: bytes | str}) as the finished unit `folder`: into a temporary
    sibling, manifest last, then renamed over whatever unfinished folder was there (over a
    finished one too with `replace`: a unit redone because what it made is gone)."""
    parent, name = os.path.split(folder.rstrip("/"))
    os.makedirs(parent, exist_ok=True)
    tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    lines = []
    for file, content in sorted(files.items()):
        if "/" in file or file == MANIFEST:
            raise ReproError(f"unit file name '{file}' is not allowed")
        data = content.encode() if isinstance(content, str) else content
        with open(os.path.join(tmp, file), "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        lines.append(f"{sha256(os.path.join(tmp, file))}  {file}\n")
    with open(os.path.join(tmp, MANIFEST), "w") as f:
        f.writelines(lines)
        f.flush()
        os.fsync(f.fileno())
    if os.path.exists(folder):
        if verify(folder) is None and not replace:
            shutil.rmtree(tmp)
            raise ReproError(f"{folder} is already a finished unit; not overwritten")
        shutil.rmtree(folder)
    os.rename(tmp, folder)


def leftovers(folder):
    """Temporary folders of an interrupted write_unit of `folder`."""
    parent, name = os.path.split(folder.rstrip("/"))
    if not os.path.isdir(parent):
        return []
    return [os.path.join(parent, e) for e in os.listdir(parent)
            if e.startswith(f".{name}.tmp-")]


def checkpoint_step(work):
    """The step a resumed run of the work dir continues from, its checkpoint's (None: none)."""
    path = os.path.join(work, "checkpoint.h5")
    if not os.path.exists(path):
        return None
    try:
        with h5py.File(path, "r") as f:
            return int(f["loop/step"][0])
    except (OSError, KeyError, ValueError, IndexError, TypeError):
        return None


PROGRESS_LINE = re.compile(r"^(\d+)/(\d+) \(")  # apb's progress lines: "3200/40000 (  8%) ..."


def logged_progress(work, tail=1 << 16):
    """(done, total) of the last progress line in the run's log, WORK.log (None: none yet)."""
    try:
        with open(work + ".log", "rb") as f:
            f.seek(max(os.fstat(f.fileno()).st_size - tail, 0))
            lines = f.read().decode(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        m = PROGRESS_LINE.match(line)
        if m and int(m.group(2)) > 0:
            return int(m.group(1)), int(m.group(2))
    return None


def work_progress(work):
    """Fraction of a work dir's run done, from its curve.csv or its checkpoint (a resume starts
    there) over config.toml's steps (0 if unknown)."""
    try:
        with open(os.path.join(work, "config.toml")) as f:
            steps = next(int(l.split("=")[1]) for l in f if l.startswith("steps ="))
    except (OSError, IndexError, ValueError, StopIteration):
        return 0.0
    try:
        with open(os.path.join(work, "curve.csv")) as f:
            last = int(f.readlines()[-1].split(",")[0])
    except (OSError, IndexError, ValueError):
        last = 0
    return min(1.0, max(last, checkpoint_step(work) or 0) / steps)


def classify(results_dir, work_dir, check=None, progress=work_progress):
    """The state of one unit from its results folder and its work dir. `check(unit_json)`
    returns a reason when a finished unit no longer fits (its backbone changed: stale);
    `progress(work_dir)` the fraction of a partial unit already done."""
    tmp = leftovers(results_dir)
    if os.path.isdir(results_dir):
        why = verify(results_dir)
        if why is None:
            reason = check(read_unit_json(results_dir)) if check else None
            return State("stale", reason) if reason else State("done")
        return State("partial", f"{results_dir}: {why}")
    if os.path.isdir(work_dir):
        p = progress(work_dir)
        where = f"{p:.0%} done" if p else "nothing evaluated yet"
        return State("partial", f"work dir {work_dir} ({where}), not finished", p)
    if tmp:
        return State("partial", f"interrupted write: {tmp[0]}")
    return State("missing")
