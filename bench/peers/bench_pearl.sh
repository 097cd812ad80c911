#!/usr/bin/env bash
# PEARL update throughput of apb (bench/pearl_bench.cc) next to the PyTorch peer
# (bench/peers/pearl_update_torch.py), in one script so both see the same machine state: ROUNDS
# rounds, each one measurement of every thread count of ours and then of the peer's. Prints the
# medians over the rounds (every round's figure in brackets) and the ratios.
#   bench/peers/bench_pearl.sh BUILD_DIR [seconds per measurement, default 5] [rounds, default 3]
# OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are unset for the peer alone (they force slower kernels).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="$1"
secs="${2:-5}"
reps="${3:-3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
load() { uptime | sed 's/.*load average://'; }
echo "# $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //'), $(nproc) cores; load at start:$(load)"
for ((r = 1; r <= reps; ++r)); do
  "$build/bench/pearl_bench" --benchmark_min_time="$secs" --benchmark_format=json \
    >"$tmp/ours.$r.json" 2>"$tmp/stages.$r.txt"
  env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE /usr/bin/python3 \
    "$root/bench/peers/pearl_update_torch.py" --threads 1 2 --seconds "$secs" --reps 1 \
    2>/dev/null | grep '^mode=' >"$tmp/peer.$r.txt"
  echo "# round $r of $reps done; load:$(load)"
done
echo "# apb's stage split (last round):"
grep '^# pearl' "$tmp/stages.$reps.txt" | tail -2
/usr/bin/python3 - "$tmp" "$reps" <<'PY'
import json, re, statistics, sys
tmp, reps = sys.argv[1], int(sys.argv[2])
ours, peer = {}, {}
for r in range(1, reps + 1):
    for b in json.load(open(f"{tmp}/ours.{r}.json"))["benchmarks"]:
        t = int(re.search(r"threads:(\d+)", b["name"])[1])
        ours.setdefault(t, []).append(b["updates/s"])
    for line in open(f"{tmp}/peer.{r}.txt"):
        f = dict(kv.split("=") for kv in line.split("(")[0].split())
        peer.setdefault(int(f["threads"]), []).append(float(f["updates_per_s_median"]))
print(f"# PEARL updates/s (16 tasks x 256 rows each), medians of {reps} interleaved rounds")
print(f"{'threads':>7} {'apb':>8} {'peer':>8} {'ratio':>6}  rounds apb | peer")
for t in sorted(ours):
    a, p = statistics.median(ours[t]), statistics.median(peer[t])
    print(f"{t:>7} {a:8.3f} {p:8.3f} {a / p:6.2f}  "
          f"{' '.join(f'{x:.3f}' for x in ours[t])} | {' '.join(f'{x:.3f}' for x in peer[t])}")
PY
