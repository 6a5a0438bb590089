# One cell on the other physics: Hopper-v5 PI (the paper's PPO setup, 5 seeds x 2M env steps) on
# C MuJoCo, to set beside results/gym/Hopper-v5-pi, trained on MJX: the same task, so the same
# distribution of results is expected (docs/performance.md, "C MuJoCo inside the program").
#   python -m pi_jax.sweep physics
base: paper
out: results/physics
seeds: 5
steps: 2e6
set: {physics: mujoco}
grid:
  env: [Hopper-v5]
  policy: [pi]
