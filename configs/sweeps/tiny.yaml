# Two cells of the tiny preset, a union of two grids: seconds per cell after compile (tests, smoke runs).
base: tiny
out: runs/sweep-tiny
grid:
  - {policy: [pi], checkpoint_every: [1]}
  - {policy: [mlp], checkpoint_every: [2]}
