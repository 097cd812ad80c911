#!/usr/bin/env bash
# PEARL split over MPI ranks is the one-process run, bit for bit: the curve, adaptation.csv and
# every dataset of policy.h5, encoder.h5 and curve.h5 equal those of `apb pearl` without
# mpirun (2 threads), for 2, 3 and 5 ranks at 1 thread on 5 training tasks (3 ranks split them
# unevenly; with 5 some rank draws no slot of a meta-batch of 4); so does the end-of-run
# checkpoint.h5, which rank 0 merges from the ranks' parts (all but rank 0's collection
# environments). A checkpoint written by 2 ranks at iteration 2 resumes with 1 process and with
# 3 ranks to the one-process run's end. More ranks than tasks, and a test-only run (--policy)
# under mpirun, are refused by name, on every rank, without hanging.
#   mpi_pearl_test.sh PATH_TO_APB PATH_TO_MPIEXEC
set -euo pipefail
apb="$1"
mpirun=("$2" --oversubscribe --allow-run-as-root -np)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
same_h5="$(dirname "$0")/../tool/same_h5_datasets.py"
cat > "$work/small.toml" <<TOML
family = "point-reach"
tasks = 5
iterations = 3
initial_steps = 60
tasks_per_iteration = 3
prior_steps = 40
posterior_steps = 20
extra_posterior_steps = 40
train_steps = 15
buffer_size = 2000
eval_every = 1
eval_episodes = 2
[pearl]
latent = 3
encoder_hidden = [16, 16]
policy_hidden = [16, 16]
meta_batch = 4
embedding_batch = 16
exp_episodes = 1
[sac]
hidden = [16, 16]
batch_size = 16
TOML
args=(pearl --preset "$work/small.toml" --seed 3)

same() { /usr/bin/python3 "$same_h5" "$@"; }
# rank 0's collection environments: their state feeds no later data, and differs with R
collection=(--except loop/sim_params sim/data sim/rng sim/episode_steps sim/episode_sum sim/obs
            sim/instability_resets)
"$apb" "${args[@]}" --threads 2 --out "$work/one" > "$work/one.log" 2>&1 ||
  { cat "$work/one.log"; fail "the one-process run failed"; }
for np in 2 3 5; do
  "${mpirun[@]}" "$np" "$apb" "${args[@]}" --threads 1 --out "$work/np$np" > "$work/np$np.log" 2>&1 ||
    { cat "$work/np$np.log"; fail "the $np-rank run failed"; }
  grep -q "# $np MPI ranks" "$work/np$np.log" || fail "the $np-rank run did not run on $np ranks"
  for f in curve.csv adaptation.csv; do
    cmp "$work/one/$f" "$work/np$np/$f" || {
      diff "$work/one/$f" "$work/np$np/$f" | head; fail "$f differs with $np ranks"; }
  done
  for f in policy.h5 encoder.h5 curve.h5; do
    same "$work/one/$f" "$work/np$np/$f"
  done
  same "$work/one/checkpoint.h5" "$work/np$np/checkpoint.h5" "${collection[@]}"
done

# stop after iteration 2 with 2 ranks; continue to 3 with 1 process, and with 3 ranks
"${mpirun[@]}" 2 "$apb" "${args[@]}" --threads 1 --iterations 2 --out "$work/half" > "$work/half.log" 2>&1 ||
  { cat "$work/half.log"; fail "the 2-rank run to iteration 2 failed"; }
cp -r "$work/half" "$work/on1"
mv "$work/half" "$work/on3"
"$apb" pearl --resume "$work/on1" --iterations 3 --threads 2 > "$work/on1.log" 2>&1 ||
  { cat "$work/on1.log"; fail "one process did not resume the 2-rank checkpoint"; }
"${mpirun[@]}" 3 "$apb" pearl --resume "$work/on3" --iterations 3 --threads 1 > "$work/on3.log" 2>&1 ||
  { cat "$work/on3.log"; fail "3 ranks did not resume the 2-rank checkpoint"; }
for d in on1 on3; do
  grep -q "resumed from .* at step 2" "$work/$d.log" || fail "$d did not resume at iteration 2"
  for f in curve.csv adaptation.csv; do
    cmp "$work/one/$f" "$work/$d/$f" || { diff "$work/one/$f" "$work/$d/$f" | head; fail "$f resumed as $d differs"; }
  done
  for f in policy.h5 encoder.h5; do same "$work/one/$f" "$work/$d/$f"; done
done

# refusals: they must name the problem and end every rank (timeout in ctest: never hang)
expect_refusal "6 MPI ranks for 5 training tasks" "${mpirun[@]}" 6 "$apb" "${args[@]}" --threads 1 \
  --out "$work/r1"
expect_refusal "--policy runs on one process" "${mpirun[@]}" 2 "$apb" "${args[@]}" --threads 1 \
  --policy "$work/one/policy.h5" --out "$work/r2"
echo "mpi_pearl_test: passed"
