"""What a result records about the machine and the code that produced it: CPU model, GEMM
kernel, commit, and the frozen apb binary that runs the units."""
import hashlib
import os
import re
import shutil
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class ReproError(Exception):
    """Bad input or state; the message names the file, unit or argument."""


def cpu_model(cpuinfo="/proc/cpuinfo"):
    """"<model name> (family F, model M)" of the first processor, as `apb --version` names it
    (src/common/cpu_info.h): the model name alone ("AMD EPYC") is the same for CPUs that differ
    twofold in speed, so rates and records need the family and model too."""
    fields = {}
    with open(cpuinfo) as f:
        for line in f:
            if not line.strip():
                if fields:
                    break  # the first processor only
                continue
            key, colon, value = line.partition(":")
            if colon and key.strip() in ("model name", "cpu family", "model") and value.strip():
                fields[key.strip()] = value.strip()
    ids = ", ".join(f"{label} {fields[key]}" for key, label in
                    (("cpu family", "family"), ("model", "model")) if key in fields)
    name = fields.get("model name", "")
    if not ids:
        return name or "unknown"
    return f"{name} ({ids})" if name else ids


def _kernel_from_flags():
    """The kernel the default build (-march=native) picks here: AVX-512F selects AVX-512."""
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("flags"):
                return "avx512" if "avx512f" in line.split() else "avx2"
    return "avx2"


_kernels = {}  # (path, mtime) -> kernel, so that each binary is asked once


def kernel_of(path):
    """The GEMM kernel family ("avx2", "avx512" or "eigen") the apb at `path` dispatches to on
    this CPU, from the `gemm:` line of its `--version`: a build limited with APB_ISA picks
    another kernel than the CPU flags suggest. A binary older than that line gets the flags'
    guess."""
    try:
        key = (path, os.stat(path).st_mtime_ns)
        out = None if key in _kernels else subprocess.run(
            [path, "--version"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError) as e:
        raise ReproError(f"{path} --version: {e}")
    if out is not None:
        line = next((l for l in out.splitlines() if l.startswith("gemm:")), None)
        _kernels[key] = line.split()[1] if line and len(line.split()) > 1 else _kernel_from_flags()
    return _kernels[key]


def gemm_kernel(binary=None):
    """The kernel a result of `binary` (a Binary) depends on; with none, that of this
    checkout's build, or the flags' guess where nothing is built yet."""
    if binary is not None:
        return binary.kernel
    built = os.path.join(ROOT, "build", "src", "tool", "apb")
    return kernel_of(built) if os.access(built, os.X_OK) else _kernel_from_flags()


def machine_key(binary=None):
    """Rates measured on one machine hold for machines with the same key."""
    slug = re.sub(r"[^a-z0-9]+", "-", cpu_model().lower()).strip("-")
    return f"{slug}-{gemm_kernel(binary)}-{os.cpu_count()}cores"


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def git(*args):
    return subprocess.run(["git", "-C", ROOT, *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def load_average():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


class Binary:
    """The apb binary the units run, frozen so that rebuilding does not change a running grid,
    and the commit it was built from."""

    def __init__(self, path, commit):
        self.path, self.commit = path, commit
        self.sha256 = sha256(path)
        self.kernel = kernel_of(path)


def given_commit(path, who=None):
    """The commit an apb binary made elsewhere says it was built from: APB_COMMIT, PATH.commit,
    or a name apb-<hex>[-dirty]; a ReproError naming `who` (default: the path) when none says."""
    commit = os.environ.get("APB_COMMIT")
    if not commit and os.path.exists(path + ".commit"):
        with open(path + ".commit") as f:
            commit = f.read().strip()
    if not commit:
        m = re.search(r"apb-([0-9a-f]{7,40})(-dirty)?$", os.path.basename(path))
        commit = m and m.group(1) + (m.group(2) or "")
    if not commit:
        raise ReproError(f"{who or path}: cannot tell which commit it was built from; "
                         "name it apb-<commit>, write PATH.commit, or set APB_COMMIT")
    return commit


def checkout_commit():
    """(this checkout's commit, "-dirty" appended while src/ or the build files have changes;
    those changes as git status lines, empty when clean)."""
    dirty = git("status", "--porcelain", "--", "src", "CMakeLists.txt", "cmake")
    return git("rev-parse", "--short=10", "HEAD") + ("-dirty" if dirty else ""), dirty


BUILT_APB = os.path.join(ROOT, "build", "src", "tool", "apb")


def commit_of(path):
    """The commit of an apb binary: this checkout's for its own build, else given_commit."""
    if os.path.exists(BUILT_APB) and os.path.samefile(path, BUILT_APB):
        return checkout_commit()[0]
    return given_commit(path)


def frozen_binary(work_dir, allow_dirty=False):
    """APB_BIN if set (its commit: given_commit); else build this checkout and copy
    build/src/tool/apb to WORK/bin/apb-<commit>."""
    given = os.environ.get("APB_BIN")
    if given:
        if not os.access(given, os.X_OK):
            raise ReproError(f"APB_BIN={given}: not an executable file")
        return Binary(os.path.abspath(given), given_commit(given, f"APB_BIN={given}"))
    commit, dirty = checkout_commit()
    if dirty and not allow_dirty:
        raise ReproError("src/ has uncommitted changes, so no commit describes the binary: "
                         "commit them, pass --allow-dirty, or set APB_BIN\n" + dirty)
    frozen = os.path.join(work_dir, "bin", f"apb-{commit}")
    if not os.path.exists(frozen) or dirty:
        subprocess.run([os.path.join(ROOT, "scripts", "build"), "apb"], check=True,
                       stdout=subprocess.DEVNULL)
        os.makedirs(os.path.dirname(frozen), exist_ok=True)
        shutil.copy2(BUILT_APB, frozen + ".tmp")
        os.replace(frozen + ".tmp", frozen)
    return Binary(frozen, commit)
