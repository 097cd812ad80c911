#!/usr/bin/env bash
# apb varibad killed with SIGKILL after a checkpoint and continued with --resume ends with
# exactly the curve, policy and test (OOD) episodes of the same run never stopped, at 2 and at
# 1 thread (the pattern of resume_test.sh, whose flags apb varibad does not all take).
#   varibad_resume_test.sh PATH_TO_APB
set -euo pipefail
apb="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
cat > "$work/small.toml" <<TOML
[varibad]
family = "point-reach"
rollout_steps = 100
steps = 2000
eval_every = 400
eval_episodes = 2
policy_hidden = [16, 16]
buffer_trajectories = 12
[varibad.vae]
batch = 3
elbo_samples = 5
decode_samples = 5
[varibad.vae.encoder]
hidden = 16
TOML
args=(varibad --preset "$work/small.toml" --tasks 3 --checkpoint-every 400 --seed 3)

"$apb" "${args[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1 || {
  cat "$work/full.log"; fail "the uninterrupted run failed"; }
grep -q "^test at step 2000 on point-reach" "$work/full.log" || fail "no test line on the OOD task"
# policy.h5 alone can act: the policy, the VAE (its belief encoder) and the normalisers of the
# end of the run (the last checkpoint's), and the learner's configuration
/usr/bin/python3 - "$work/full/policy.h5" "$work/full/checkpoint.h5" <<'PY' || fail "policy.h5 is not the run's end"
import sys, tomllib
import h5py, numpy as np
policy, ckpt = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
pairs = {"actor/params": "learner/nn/policy/params", "vae/params": "learner/nn/vae/params",
         "norm/obs": "learner/norm/obs", "norm/belief": "learner/norm/belief"}
for mine, theirs in pairs.items():
    names = sorted(policy[mine].keys())
    assert names and names == sorted(ckpt[theirs].keys()), (mine, names)
    for n in names:
        assert np.array_equal(policy[mine][n][()], ckpt[theirs][n][()]), f"{mine}/{n}"
config = tomllib.loads(policy.attrs["varibad_config"].decode())
assert config["vae"]["encoder"]["hidden"] == 16 and config["policy_hidden"] == [16, 16], config
PY


same_as_full() {
  grep -q "resumed from" "$1.resumed.log" || fail "resume in $1 did not load the checkpoint"
  cmp "$work/full/curve.csv" "$1/curve.csv" || {
    diff "$work/full/curve.csv" "$1/curve.csv" | head; fail "curves differ in $1"; }
  cmp "$work/full/policy.h5" "$1/policy.h5" > /dev/null ||
    /usr/bin/python3 "$(dirname "$0")/same_h5_datasets.py" "$work/full/policy.h5" "$1/policy.h5"
  # the test on the OOD task and the training tasks' episodes, in the files and the last line
  for f in adaptation.csv eval_episodes.csv; do
    cmp "$work/full/$f" "$1/$f" || fail "$f differs in $1"
  done
  [[ "$(grep '^test at step' "$work/full.log")" == "$(grep '^test at step' "$1.resumed.log")" ]] ||
    fail "the last test line differs in $1"
}

start_and_kill "$work/a"
"$apb" varibad --resume "$work/a" > "$work/a.resumed.log" 2>&1 || {
  cat "$work/a.resumed.log"; fail "resume of $work/a failed"; }
same_as_full "$work/a"

start_and_kill "$work/b"
"$apb" "${args[@]}" --threads 1 --resume "$work/b" > "$work/b.resumed.log" 2>&1 || {
  cat "$work/b.resumed.log"; fail "resume of $work/b at 1 thread failed"; }
same_as_full "$work/b"
echo "varibad_resume_test: passed"
