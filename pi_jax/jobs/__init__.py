"""Grids of training runs as submitit jobs (`python -m pi_jax.sweep`): `grid` (the sweep file and
its cells), `status` (what a cell's directory holds and what it needs next), `cell_job` (one
cell's job: its `train.py` and `evaluate` processes, watched for stalls, requeued on SLURM's
warning), `executors` (submitit's local and SLURM executors, the local loop). Each cell is an
ordinary run directory. May import: pi_jax.run and the shared modules; it trains only through
subprocesses, never in its own process.
"""
