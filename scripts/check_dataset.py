#!/usr/bin/python3
"""Reads an apb dataset with h5py exactly as a D4RL user would and checks the documented
layout (docs/datasets.md): keys, dtypes, shapes, attributes, each dataset's filters against the
`layout` attribute, episode starts, and each dataset's `crc32c` attribute against its values
(recomputed here independently of apb's C++ for files of up to 4 MiB of values).

usage: /usr/bin/python3 scripts/check_dataset.py FILE [N OBS_DIM ACT_DIM]
Exit 0: the file matches; 1: it does not (reason on stderr); 2: usage; 3: h5py/numpy missing.
"""
import sys

try:
    import h5py
    import numpy as np
except ImportError as e:  # the C++ test treats this as a failure, never a skip
    print(f"check_dataset: cannot import h5py/numpy: {e}", file=sys.stderr)
    sys.exit(3)

KEYS = {"observations", "next_observations", "actions", "rewards", "terminals", "timeouts",
        "episode_starts"}
ATTRS = {"format", "format_version", "task_family", "task_param", "seed", "policy_source",
         "horizon", "code_version", "obs_dim", "act_dim", "num_transitions", "num_episodes",
         "complete", "layout"}


def fail(msg):
    print(f"check_dataset: {sys.argv[1]}: {msg}", file=sys.stderr)
    sys.exit(1)


def filters(d):
    """The layout name (DatasetOptions::Layout) of dataset d's filters, as h5py sees them."""
    name = "none"
    if d.compression == "gzip":
        name = ("shuffle-" if d.shuffle else "") + f"gzip{d.compression_opts}"
    elif d.compression is not None or d.shuffle:
        name = f"unsupported({d.compression}, shuffle={d.shuffle})"
    return name + "+fletcher32" if d.fletcher32 else name


def text(a):
    return a.decode() if isinstance(a, bytes) else str(a)


def crc32c_table():
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


def crc32c(data, table=crc32c_table()):
    """CRC-32C (Castagnoli) of bytes, as storage/crc32c.cc computes it."""
    c = 0xFFFFFFFF
    for b in data:
        c = table[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


CRC_LIMIT = 4 << 20  # bytes of values the pure-Python CRC checks (about a second)


def main():
    if len(sys.argv) not in (2, 5):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    with h5py.File(sys.argv[1], "r") as f:
        if set(f.keys()) != KEYS:
            fail(f"keys {sorted(f.keys())}, expected {sorted(KEYS)}")
        missing = ATTRS - set(f.attrs.keys())
        if missing:
            fail(f"attributes missing: {sorted(missing)}")
        n = int(f.attrs["num_transitions"])
        ds, da = int(f.attrs["obs_dim"]), int(f.attrs["act_dim"])
        if len(sys.argv) == 5 and (n, ds, da) != tuple(int(a) for a in sys.argv[2:5]):
            fail(f"(N, obs_dim, act_dim) = {(n, ds, da)}, expected {tuple(sys.argv[2:5])}")
        want = {"observations": (np.float32, (n, ds)), "next_observations": (np.float32, (n, ds)),
                "actions": (np.float32, (n, da)), "rewards": (np.float32, (n,)),
                "terminals": (np.bool_, (n,)), "timeouts": (np.bool_, (n,)),
                "episode_starts": (np.int64, (int(f.attrs["num_episodes"]),))}
        layout = text(f.attrs["layout"])
        for key, (dtype, shape) in want.items():
            d = f[key]
            if d.dtype != dtype or d.shape != shape:
                fail(f"'{key}': {d.dtype} {d.shape}, expected {np.dtype(dtype)} {shape}")
            if d.chunks is None or d.maxshape[0] is not None:
                fail(f"'{key}': not chunked and extendible")
            if filters(d) != layout:
                fail(f"'{key}': filters {filters(d)}, but attribute 'layout' is {layout}")
        if text(f.attrs["format"]) != "apb-dataset" or int(f.attrs["complete"]) != 1:
            fail("not a complete apb-dataset")
        if text(f.attrs.get("integrity", b"")) != "crc32c":
            fail("attribute 'integrity' is not 'crc32c'")
        checked = 0
        for key in want:
            if "crc32c" not in f[key].attrs:
                fail(f"'{key}': attribute 'crc32c' missing")
            values = f[key][()]
            raw = values.astype(values.dtype.newbyteorder("<")).tobytes()
            if checked + len(raw) <= CRC_LIMIT:
                checked += len(raw)
                if crc32c(raw) != int(f[key].attrs["crc32c"]):
                    fail(f"'{key}': values do not match attribute 'crc32c'")
        ends = np.logical_or(f["terminals"][:], f["timeouts"][:])
        starts = np.concatenate([[0], np.nonzero(ends[:-1])[0] + 1]) if n else np.zeros(0)
        if not np.array_equal(starts, f["episode_starts"][:]):
            fail("'episode_starts' does not match terminals/timeouts")
        for key in ("observations", "next_observations", "actions", "rewards"):
            if not np.all(np.isfinite(f[key][:])):
                fail(f"'{key}' has non-finite values")
    print(f"check_dataset: {sys.argv[1]}: ok ({n} transitions, layout {layout}, "
          f"{checked} bytes CRC-checked)")


main()
