"""Every metric of a few updates and every leaf of the final state, for several presets, saved to
compare two builds bit for bit on one machine: `python fingerprint.py OUT.npz` on each build, then
`python compare.py A.npz B.npz` (it prints how many arrays differ, and by how much)."""

import sys

import pi_jax

pi_jax.setup()
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from pi_jax import config as config_lib  # noqa: E402
from pi_jax.config import as_run  # noqa: E402
from pi_jax.run.experiment import build_program, seed_keys  # noqa: E402

CASES = {
    "tiny": ("tiny", {}, 2),
    "tiny-hopper": ("tiny", {"env": "hopper"}, 2),
    "paper-hopper-pi": ("paper", {"env": "hopper", "policy": "pi"}, 2),
    "balanced-hopper-pi": ("balanced", {"env": "hopper", "policy": "pi"}, 1),
    "paper-reacher-mlp": ("paper", {"env": "reacher", "policy": "mlp"}, 1),
    "paper-reacher-scn": ("paper", {"env": "reacher", "policy": "scn"}, 1),
    "tiny-targetkl": ("tiny", {"target_kl": 0.001}, 2),
}
out = sys.argv[1]
names = sys.argv[2:] or list(CASES)
result = {}
for name in names:
    base, values, updates = CASES[name]
    cfg = as_run(config_lib.from_dict(values, base=config_lib.load(base)).replace(updates_per_chunk=updates))
    program = build_program(cfg)
    state = program.place(program.init(seed_keys(cfg.seeds)))
    state, metrics = program.chunk(state, jnp.int32(updates))
    for k, v in metrics.items():
        result[f"{name}/metric/{k}"] = np.asarray(v)
    for i, leaf in enumerate(jax.tree.leaves((state.params, state.opt_state))):
        result[f"{name}/state/{i}"] = np.asarray(leaf)
    print(name, "done", flush=True)
np.savez(out, **result)
