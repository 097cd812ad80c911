#!/usr/bin/env bash
# Issue 18 at the command line: files that never lie. Each block names the defect it covers.
#   files_test.sh PATH_TO_APB
# The disk-full block needs root (a tmpfs is mounted); elsewhere it is skipped with a note.
set -euo pipefail
apb="$1"
repo="$(cd "$(dirname "$0")/../.." && pwd)"
work="$(mktemp -d)"
full="$work/full"
cleanup() { mountpoint -q "$full" 2>/dev/null && umount -l "$full"; rm -rf "$work"; }
trap cleanup EXIT
source "$(dirname "$0")/../shell_lib.sh"
cat > "$work/small.toml" <<'TOML'
[td3]
hidden = [32, 32]
batch_size = 32
TOML
run=(td3 --preset "$work/small.toml" --family point-reach --param 1.0 --steps 600
     --start-steps 300 --eval-every 300 --eval-episodes 1 --seed 3)
"$apb" "${run[@]}" --out "$work/run" > "$work/run.log" 2>&1 || { cat "$work/run.log"; fail "td3"; }
"$apb" collect --policy "$work/run/policy.h5" --transitions 600 --horizon 50 --envs 4 \
  --out "$work/demos.h5" > /dev/null

# defect 5: special files and symbolic links are never replaced
expect_refusal "refusing to replace it" "$apb" collect --policy "$work/run/policy.h5" \
  --transitions 10 --out /dev/null
[[ -c /dev/null ]] || fail "/dev/null is no longer a device"
mkfifo "$work/fifo"
ln -s "$work/demos.h5" "$work/link.h5"
expect_refusal "is a FIFO" "$apb" collect --policy "$work/run/policy.h5" --transitions 10 \
  --out "$work/fifo"
expect_refusal "is a symbolic link" "$apb" collect --policy "$work/run/policy.h5" \
  --transitions 10 --out "$work/link.h5"
[[ -p "$work/fifo" && -L "$work/link.h5" ]] || fail "a FIFO or link was replaced"
echo "files_test: special files and links refused and left alone"

# defect 9: a FIFO (or device, or directory) as an input is refused at once, not read forever
expect_refusal "is a FIFO, not a regular file" "$apb" collect --policy "$work/fifo" --out "$work/x.h5"
expect_refusal "is a FIFO, not a regular file" "$apb" export --in "$work/fifo" --out "$work/m"
expect_refusal "character device" "$apb" bc --demos /dev/zero --mode full --out "$work/bc"
expect_refusal "is a directory" "$apb" export --in "$work" --out "$work/m"
echo "files_test: special input files refused"

# defect 10 (bc's, collect's, export's own flags) and defect 3 (demos of another width)
expect_refusal "--lr must be finite" "$apb" bc --demos "$work/demos.h5" --mode full --lr nan --out "$work/bc"
expect_refusal "--batch must be in" "$apb" bc --demos "$work/demos.h5" --mode full --batch 2000000000 --out "$work/bc"
expect_refusal "--envs must be in" "$apb" collect --policy "$work/run/policy.h5" --envs 100000 --out "$work/x.h5"
# defect 12: a --dump that cannot be written is refused before the run starts
expect_refusal "is a directory; give a file name" "$apb" "${run[@]}" --dump "$work" --out "$work/d1"
expect_refusal "no directory $work/none to write it in" "$apb" "${run[@]}" --dump "$work/none/d.h5" \
  --out "$work/d2"
[[ ! -e "$work/d1/curve.csv" && ! -e "$work/d2/curve.csv" ]] || fail "a refused --dump ran anyway"
expect_refusal "--dataset-id 'a/b-v0'" "$apb" export --in "$work/demos.h5" --dataset-id a/b-v0 --out "$work/m"
/usr/bin/python3 - "$work/demos.h5" "$work/wide.h5" <<'PY'
import shutil, sys
import h5py, numpy as np
shutil.copy(sys.argv[1], sys.argv[2])
with h5py.File(sys.argv[2], "a") as f:  # point-reach demos labelled as halfcheetah's
    f.attrs["task_family"] = np.bytes_("halfcheetah")
    f.attrs["task_param"] = np.float64(0.0)
PY
expect_refusal "but family halfcheetah has 17, 6" "$apb" bc --demos "$work/wide.h5" --mode full \
  --updates 5 --out "$work/bc"
[[ ! -e "$work/bc/policy.h5" ]] || fail "bc trained on demos of another width"
echo "files_test: flags and demo widths checked before anything runs"

# defect 2: values changed behind the checksums are refused, not read
/usr/bin/python3 - "$work/demos.h5" "$work/flip.h5" <<'PY'
import shutil, sys
import h5py
shutil.copy(sys.argv[1], sys.argv[2])
with h5py.File(sys.argv[2], "a") as f:
    f["rewards"][3] = f["rewards"][3] + 1  # h5py keeps HDF5's checksums valid, not ours
PY
expect_refusal "'rewards': values do not match their crc32c checksum" "$apb" export \
  --in "$work/flip.h5" --out "$work/m"

# the Minari export loads as Minari 0.4 and 0.5 read it
"$apb" export --in "$work/demos.h5" --out "$work/minari" > /dev/null
/usr/bin/python3 "$repo/scripts/check_minari.py" "$work/minari"

# defect 1: a full disk fails by name, without a signal, keeping the previous files
if [[ $EUID -ne 0 ]] || ! { mkdir -p "$full" && mount -t tmpfs -o size=1m tmpfs "$full"; } 2>/dev/null; then
  echo "files_test: disk-full block skipped (needs root to mount a tmpfs)"
  echo "files_test: passed"
  exit 0
fi
expect_refusal "disk full" "$apb" "${run[@]}" --set td3.hidden=[256,256] --checkpoint-every 300 \
  --out "$full/run"
if [[ -e "$full/run/checkpoint.h5" ]]; then  # a checkpoint that was written must be whole
  /usr/bin/python3 -c "import h5py, sys; h5py.File(sys.argv[1], 'r').visit(len)" "$full/run/checkpoint.h5"
fi
rm -rf "$full"/*
cp "$work/demos.h5" "$full/demos.h5"
expect_refusal "disk full" "$apb" collect --policy "$work/run/policy.h5" --transitions 100000 \
  --out "$full/demos.h5"
cmp "$work/demos.h5" "$full/demos.h5" || fail "collect on a full disk changed the previous file"
ls "$full" | grep -q partial && fail "collect left a partial file on a full disk"
"$apb" export --in "$work/demos.h5" --out "$full/m" > /dev/null
cp -r "$full/m" "$work/m.before"
head -c 600k /dev/zero > "$full/filler"
"$apb" collect --policy "$work/run/policy.h5" --transitions 20000 --horizon 50 \
  --out "$work/big.h5" > /dev/null
expect_refusal "disk full" "$apb" export --in "$work/big.h5" --out "$full/m"
diff -r "$work/m.before" "$full/m" || fail "export on a full disk changed the previous export"
rm -f "$full/filler"
head -c 900k /dev/zero > "$full/filler"
expect_refusal "disk full" "$apb" bc --demos "$work/demos.h5" --mode full --updates 2 \
  --eval-episodes 1 --eval-horizon 10 --hidden 256 256 --out "$full/bc"
[[ ! -e "$full/bc/policy.h5" ]] || fail "bc left a policy.h5 on a full disk"
echo "files_test: full disk: td3, collect, export and bc fail by name and keep what was there"
echo "files_test: passed"
