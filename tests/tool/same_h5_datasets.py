#!/usr/bin/python3
"""Exit 0 when every dataset of HDF5 file A exists in B with equal values (and A has some);
otherwise print what differs, prefixed FAIL, and exit 1. The shell tests' bit-for-bit check of
policy and backbone files (their attributes, such as the command line, may differ).
  same_h5_datasets.py A B [--except NAME ...]   (NAME: datasets left out of the comparison)
"""
import sys

import h5py
import numpy as np

a, b = (h5py.File(p, "r") for p in sys.argv[1:3])
left_out = sys.argv[4:] if sys.argv[3:4] == ["--except"] else []
names = []
a.visititems(lambda n, o: names.append(n)
             if isinstance(o, h5py.Dataset) and n not in left_out else None)
if not names:
    sys.exit(f"FAIL: no datasets in {sys.argv[1]}")
for n in names:
    if n not in b or not np.array_equal(a[n][()], b[n][()]):
        sys.exit(f"FAIL: dataset {n} differs in {sys.argv[2]}")
print(f"{sys.argv[2]}: its {len(names)} datasets equal those of {sys.argv[1]}")
