"""Do seeds 1-5 train bit for bit alike in a 5-seed program and in a 10-seed one?

    python docs/results/learner-profile-2026-12-25/seed_count.py paper Hopper-v5 pi 2

Trains `updates` updates of the config with 5 seeds and with 10 (one program each, the seeds split
over this machine's CPU devices as the trainer splits them) and compares seeds 1-5: every metric
of every update and every leaf of the final TrainState. Prints, per update, which metrics differ
and by how much (relative).
"""

import sys

import pi_jax

pi_jax.setup()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from pi_jax import config as config_lib  # noqa: E402
from pi_jax.config import as_run  # noqa: E402
from pi_jax.run.experiment import build_program, seed_keys  # noqa: E402

base, env, policy, updates = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
out = {}
for seeds in (5, 10):
    values = {"env": env, "policy": policy, "seeds": seeds, "updates_per_chunk": updates}
    config = as_run(config_lib.from_dict(values, base=config_lib.load(base)))
    program = build_program(config)
    state = program.place(program.init(seed_keys(config.seeds)))
    state, metrics = program.chunk(state, jnp.int32(updates))
    out[seeds] = (
        jax.tree.map(lambda x: np.asarray(x)[:5], metrics),
        [np.asarray(leaf)[:5] for leaf in jax.tree.leaves(state)],
    )
(m5, s5), (m10, s10) = out[5], out[10]
differing = [k for k in m5 if not np.array_equal(m5[k], m10[k], equal_nan=True)]
leaves = sum(not np.array_equal(a, b) for a, b in zip(s5, s10))
print(f"{base} {env} {policy}: {len(differing)} of {len(m5)} metrics and {leaves} of {len(s5)} state leaves differ")
for u in range(updates):
    names = [k for k in m5 if not np.array_equal(m5[k][:, u], m10[k][:, u], equal_nan=True)]
    worst = max(
        (np.nanmax(np.abs(m5[k][:, u] - m10[k][:, u]) / (np.abs(m5[k][:, u]) + 1e-30)) for k in names), default=0.0
    )
    print(f"update {u + 1}: {len(names)} metrics differ, by at most {worst:.1e} relative: {', '.join(names)}")
