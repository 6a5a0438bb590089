"""`python compare.py A.npz B.npz`: which arrays of two fingerprints (fingerprint.py) differ."""

import sys

import numpy as np

a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
assert set(a.files) == set(b.files), set(a.files) ^ set(b.files)
bad = [k for k in a.files if not np.array_equal(a[k], b[k], equal_nan=True)]
print(f"{len(a.files)} arrays, {len(bad)} differ")
for k in bad[:30]:
    d = np.nanmax(np.abs(a[k] - b[k]) / (np.abs(a[k]) + 1e-30))
    print(" ", k, f"max rel diff {d:.2e}")
