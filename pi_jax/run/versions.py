"""The versions of the libraries that a run's numbers depend on.

`summary.json` records them (`versions`), and `python -m pi_jax.report` notes when
the runs it compares used different ones: results in RL move with library
versions, so a figure is only comparable with figures from the same stack.
"""

from __future__ import annotations

from importlib import metadata

PACKAGES = ("jax", "jaxlib", "flax", "optax", "brax", "mujoco", "mujoco-mjx", "orbax-checkpoint")
"""Distribution names, as pip and requirements.lock spell them."""


def installed() -> dict[str, str]:
    """{package: installed version} for `PACKAGES` ("not installed" for one that is missing)."""
    return {name: _version(name) for name in PACKAGES}


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"
