#!/usr/bin/env bash
# apb maml --policy FILE (no meta-training, the OOD test of FILE's θ) gives the OOD curve of
# the run that wrote FILE bit for bit, at another thread count; it accepts another test but
# refuses other meta-training settings, a policy file without a record of them, --resume and a
# directory holding a run. A file of an older apb maml (no record) is checked against the
# config.toml beside it.
#   maml_test_only_test.sh PATH_TO_APB VARIANT
set -euo pipefail
apb="$1"
variant="${2:-maml}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
tiny_maml_preset "$variant" 400 > "$work/tiny.toml"
args=(maml --variant "$variant" --preset "$work/tiny.toml" --seed 3)
other_seed=(maml --variant "$variant" --preset "$work/tiny.toml" --seed 4)
"$apb" "${args[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1 ||
  { cat "$work/full.log"; fail "the full run failed"; }

"$apb" "${args[@]}" --threads 1 --policy "$work/full/policy.h5" --out "$work/t" > "$work/t.log" 2>&1 ||
  { cat "$work/t.log"; fail "the test-only run failed"; }
cmp "$work/full/ood_curve.csv" "$work/t/ood_curve.csv" ||
  { diff "$work/full/ood_curve.csv" "$work/t/ood_curve.csv" | head; fail "OOD curves differ"; }
[[ -f "$work/t/config.toml" && -f "$work/t/machines.txt" ]] || fail "no config.toml or machines.txt"
[[ ! -e "$work/t/curve.csv" && ! -e "$work/t/policy.h5" ]] || fail "a test-only run wrote training files"
grep -q "no meta-training" "$work/t.log" || fail "the log does not say that nothing was meta-trained"

# another test (one test-time step): its rows are the first rows of the full run's
"$apb" "${args[@]}" --set test.steps=1 --policy "$work/full/policy.h5" --out "$work/t1" > "$work/t1.log" 2>&1 ||
  { cat "$work/t1.log"; fail "a test-only run with another test failed"; }
grep -E '^[0-9.]+,[01],' "$work/full/ood_curve.csv" | cmp - <(tail -n +2 "$work/t1/ood_curve.csv") ||
  fail "one test-time step does not give the full run's first rows"

# a task listed twice: its first test is the full run's, its second other draws of the same task
"$apb" "${args[@]}" --set "test.params=[0.5, 0.5]" --policy "$work/full/policy.h5" \
  --out "$work/twice" > "$work/twice.log" 2>&1 || { cat "$work/twice.log"; fail "a repeated task failed"; }
grep '^0.5,' "$work/full/ood_curve.csv" > "$work/once.csv"
head -n 4 "$work/twice/ood_curve.csv" | tail -n 3 | cmp - "$work/once.csv" ||
  fail "the first test of a repeated task is not the full run's"
tail -n 3 "$work/twice/ood_curve.csv" | cmp -s - "$work/once.csv" &&
  fail "the second test of a repeated task repeats the first's draws"
[[ $(grep -c '^0.5,' "$work/twice/ood_curve.csv") == 6 ]] || fail "a repeated task is not tested twice"

expect_refusal "meta-trained with other settings than this run's ([learner] 'inner_lr" \
  "$apb" "${args[@]}" --set learner.inner_lr=0.5 --policy "$work/full/policy.h5" --out "$work/r1"
expect_refusal "'seed = 3' there, 'seed = 4' here" \
  "$apb" "${other_seed[@]}" --policy "$work/full/policy.h5" --out "$work/r2"
expect_refusal "nothing to --resume" "$apb" maml --policy "$work/full/policy.h5" --resume "$work/full"
expect_refusal "already holds a run" "$apb" "${args[@]}" --policy "$work/full/policy.h5" --out "$work/full"
expect_refusal "policy_kind" "$apb" "${args[@]}" --policy "$work/full/curve.h5" --out "$work/r3"

# an older file without the record: checked against the config.toml beside it
mkdir "$work/old"
cp "$work/full/policy.h5" "$work/old/policy.h5"
/usr/bin/python3 -c "import h5py, sys; del h5py.File(sys.argv[1], 'r+').attrs['maml_meta_training']" \
  "$work/old/policy.h5"
expect_refusal "records no meta-training" \
  "$apb" "${args[@]}" --policy "$work/old/policy.h5" --out "$work/r4"
cp "$work/full/config.toml" "$work/old/config.toml"
"$apb" "${args[@]}" --policy "$work/old/policy.h5" --out "$work/t2" > "$work/t2.log" 2>&1 ||
  { cat "$work/t2.log"; fail "an older file with its config.toml beside it was refused"; }
cmp "$work/full/ood_curve.csv" "$work/t2/ood_curve.csv" || fail "OOD curves differ (older file)"
expect_refusal "'seed = 3' there, 'seed = 4' here" \
  "$apb" "${other_seed[@]}" --policy "$work/old/policy.h5" --out "$work/r5"
echo "maml_test_only_test ($variant): passed"
