#!/usr/bin/env bash
# Meta-training split over MPI ranks is the one-process run, bit for bit: the curve and every
# dataset of backbone.h5 (the backbone and all tasks' adapters) equal those of `apb meta-train`
# without mpirun, for 2 and 3 ranks (3 does not divide the 8 tasks evenly) and any thread count;
# so does the end-of-run checkpoint.h5, which rank 0 merges from the ranks' parts (all but the
# progress line's loss, a value of rank 0's tasks alone). A checkpoint written by 2 ranks
# resumes with 1 process and with 3 ranks to the one-process run's end. replay_states.h5, the
# sample of every task's replay buffer, is gathered to rank 0 and equals one process's too.
# What a multi-rank run cannot do is refused by name, on every rank, without hanging.
#   mpi_meta_train_test.sh PATH_TO_APB PATH_TO_MPIEXEC
set -euo pipefail
apb="$1"
mpirun=("$2" --oversubscribe --allow-run-as-root -np)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
cat > "$work/small.toml" <<TOML
[meta_train]
family = "point-reach"
steps = 600
start_steps = 200
eval_every = 200
eval_episodes = 2
[meta_train.td3]
hidden = [16, 16]
batch_size = 32
TOML
args=(meta-train --preset "$work/small.toml" --tasks 8 --seed 5)

same() { /usr/bin/python3 "$(dirname "$0")/../tool/same_h5_datasets.py" "$@"; }
"$apb" "${args[@]}" --threads 2 --out "$work/one" > "$work/one.log" 2>&1 ||
  { cat "$work/one.log"; fail "the one-process run failed"; }
for np in 2 3; do
  "${mpirun[@]}" "$np" "$apb" "${args[@]}" --threads 1 --out "$work/np$np" > "$work/np$np.log" 2>&1 ||
    { cat "$work/np$np.log"; fail "the $np-rank run failed"; }
  grep -q "# $np MPI ranks" "$work/np$np.log" || fail "the $np-rank run did not run on $np ranks"
  cmp "$work/one/curve.csv" "$work/np$np/curve.csv" || {
    diff "$work/one/curve.csv" "$work/np$np/curve.csv" | head; fail "curves differ with $np ranks"; }
  same "$work/one/backbone.h5" "$work/np$np/backbone.h5"
  same "$work/one/checkpoint.h5" "$work/np$np/checkpoint.h5" --except loop/last_loss
  same "$work/one/replay_states.h5" "$work/np$np/replay_states.h5"
done

# stop at step 400 with 2 ranks; continue to 600 with 1 process, and with 3 ranks
"${mpirun[@]}" 2 "$apb" "${args[@]}" --threads 1 --steps 400 --out "$work/half" > "$work/half.log" 2>&1 ||
  { cat "$work/half.log"; fail "the 2-rank run to step 400 failed"; }
cp -r "$work/half" "$work/on1"
mv "$work/half" "$work/on3"
"$apb" meta-train --resume "$work/on1" --steps 600 --threads 2 > "$work/on1.log" 2>&1 ||
  { cat "$work/on1.log"; fail "one process did not resume the 2-rank checkpoint"; }
"${mpirun[@]}" 3 "$apb" meta-train --resume "$work/on3" --steps 600 --threads 1 > "$work/on3.log" 2>&1 ||
  { cat "$work/on3.log"; fail "3 ranks did not resume the 2-rank checkpoint"; }
for d in on1 on3; do
  grep -q "resumed from .* at step 400" "$work/$d.log" || fail "$d did not resume at step 400"
  cmp "$work/one/curve.csv" "$work/$d/curve.csv" || {
    diff "$work/one/curve.csv" "$work/$d/curve.csv" | head; fail "the curve resumed as $d differs"; }
  same "$work/one/backbone.h5" "$work/$d/backbone.h5"
done

# refusals: they must name the problem and end every rank (timeout in ctest: never hang)
expect_refusal "9 ranks for 8 learners" "${mpirun[@]}" 9 "$apb" "${args[@]}" --threads 1 --out "$work/r1"
expect_refusal "only meta-train and pearl run over several MPI ranks" "${mpirun[@]}" 2 "$apb" td3 \
  --family point-reach --steps 100 --out "$work/r3"
echo "mpi_meta_train_test: passed"
