# A 2 x 2 sweep of the tiny preset: seconds per cell after compile (tests, smoke runs).
base: tiny
out: runs/sweep-tiny
grid:
  policy: [pi, mlp]
  checkpoint_every: [1, 2]
