"""`scripts/reproduce run --commit`: each finished unit goes into git as soon as it is written
(its results folder, its backbone or expert, this machine's calibration), so that a run
directory lost with its machine loses at most the unit in progress. Only those paths are
committed: whatever else is staged stays staged."""
import os
import subprocess
import time

from .machine import ReproError

LOCKED = "index.lock"  # another git command holds the index: wait for it


def _git(repo, *args):
    return subprocess.run(["git", "-C", repo, *args], capture_output=True, text=True)


def repository(folders):
    """The one git work tree holding every folder in `folders`, and a committer identity;
    refuses by name before any unit runs."""
    tops = set()
    for folder in folders:
        probe = folder
        while not os.path.isdir(probe):  # a folder the run has not made yet
            probe = os.path.dirname(probe)
        top = _git(probe, "rev-parse", "--show-toplevel")
        if top.returncode != 0:
            raise ReproError(f"--commit: {folder} is not in a git work tree")
        tops.add(top.stdout.strip())
    if len(tops) != 1:
        raise ReproError(f"--commit: the results and backbones are in different git work "
                         f"trees ({', '.join(sorted(tops))})")
    repo = tops.pop()
    ident = _git(repo, "var", "GIT_COMMITTER_IDENT")
    if ident.returncode != 0:
        raise ReproError(f"--commit: git in {repo} has no committer identity (git config "
                         f"user.name and user.email): {ident.stderr.strip()}")
    return repo


def commit(repo, paths, message, tries=10, wait_s=3.0):
    """Commits `paths` (files or folders, removals too) alone with `message`; returns None, or
    why not (after `tries` attempts while another git command holds the index)."""
    paths = [os.path.relpath(p, repo) for p in paths if os.path.exists(p)]
    for attempt in range(tries):
        out = _git(repo, "add", "-A", "--", *paths)
        if out.returncode == 0:
            if _git(repo, "diff", "--cached", "--quiet", "--", *paths).returncode == 0:
                return None  # the same files are in git already
            out = _git(repo, "commit", "-q", "-m", message, "--", *paths)
            if out.returncode == 0:
                return None
        if LOCKED not in out.stderr or attempt + 1 == tries:
            return out.stderr.strip() or f"git exited {out.returncode}"
        time.sleep(wait_s)
