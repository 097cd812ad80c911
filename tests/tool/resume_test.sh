#!/usr/bin/env bash
# A training run killed with SIGKILL after a checkpoint and continued with
# `apb td3 --resume DIR` ends with exactly the curve and policy of the same run never stopped.
#   resume_test.sh PATH_TO_APB
set -euo pipefail
apb="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cat > "$work/small.toml" <<'TOML'
[td3]
hidden = [32, 32]
batch_size = 32
TOML
args=(td3 --preset "$work/small.toml" --family point-reach --param 1.0 --seeds 2 --steps 4000
      --start-steps 300 --eval-every 400 --checkpoint-every 400 --seed 3)

"$apb" "${args[@]}" --out "$work/full" > "$work/full.log" 2>&1

"$apb" "${args[@]}" --out "$work/killed" > "$work/killed.log" 2>&1 &
pid=$!
for _ in $(seq 600); do
  [[ -f "$work/killed/checkpoint.h5" ]] && break
  sleep 0.05
done
kill -KILL "$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
[[ -f "$work/killed/checkpoint.h5" ]] || { echo "FAIL: no checkpoint was written"; exit 1; }
if cmp -s "$work/full/curve.csv" "$work/killed/curve.csv"; then
  echo "FAIL: the run finished before it could be killed; nothing was tested"; exit 1
fi

"$apb" td3 --resume "$work/killed" > "$work/resumed.log" 2>&1 || {
  cat "$work/resumed.log"; echo "FAIL: resume failed"; exit 1; }
grep -q "resumed from" "$work/resumed.log" || { echo "FAIL: resume did not load the checkpoint"; exit 1; }
cmp "$work/full/curve.csv" "$work/killed/curve.csv" || {
  diff "$work/full/curve.csv" "$work/killed/curve.csv" | head; echo "FAIL: curves differ"; exit 1; }
/usr/bin/python3 - "$work/full/policy.h5" "$work/killed/policy.h5" <<'PY'
import sys
import h5py
import numpy as np
a, b = (h5py.File(p, "r") for p in sys.argv[1:3])
names = []
a.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
assert names, "no datasets in the policy file"
for n in names:
    if not np.array_equal(a[n][()], b[n][()]):
        sys.exit(f"FAIL: policy dataset {n} differs")
print(f"resume_test: {len(names)} policy datasets and the curve are identical")
PY

# bad resumes: a directory that is no run, and another command's run
if "$apb" td3 --resume "$work/nothing" > "$work/bad.log" 2>&1; then echo "FAIL: resumed nothing"; exit 1; fi
grep -q "command.txt not found" "$work/bad.log" || { cat "$work/bad.log"; exit 1; }
if "$apb" meta-train --resume "$work/full" > "$work/bad.log" 2>&1; then echo "FAIL: wrong command"; exit 1; fi
grep -q "made by 'apb td3'" "$work/bad.log" || { cat "$work/bad.log"; exit 1; }
args[-1]=4  # another seed: not the run that wrote the checkpoint
if "$apb" "${args[@]}" --resume "$work/full" > "$work/bad.log" 2>&1; then echo "FAIL: resumed another run"; exit 1; fi
grep -q "different run configuration: 'seed = 3' in the checkpoint, 'seed = 4' now" "$work/bad.log" || {
  cat "$work/bad.log"; exit 1; }
echo "resume_test: passed"
