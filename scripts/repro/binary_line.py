"""`python3 -m repro.binary_line APB`: the line an in-distribution check files as binary.txt
(scripts/maml_in_distribution, scripts/pearl_in_distribution --keep), known before the run:
"binary: NAME (commit C), sha256 S". Exits 1, naming the binary, when its commit is not known
(this checkout's build, or a frozen copy named apb-<commit>)."""
import os
import sys

from .machine import ReproError, commit_of, sha256


def main():
    path = sys.argv[1]
    try:
        commit = commit_of(path)
    except ReproError as e:
        sys.exit(f"--keep: {e}")
    print(f"binary: {os.path.basename(path)} (commit {commit}), sha256 {sha256(path)}")


if __name__ == "__main__":
    main()
