"""What we ship: a jax without the known CPU miscompile, and the locked versions installed."""

import pathlib

import jax
import jax.numpy as jnp
import numpy as np
from packaging.requirements import Requirement

from pi_jax.run import versions

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_jitted_vmapped_matvec_then_sum_is_exact_past_32768_rows():
    """jax-ml/jax#39103: jax/jaxlib 0.10.2 return 1065369600 (not 2**30) for the last row here."""
    n = 32_769
    i = jnp.arange(n, dtype=jnp.float32)
    x = jnp.stack((i, jnp.zeros_like(i), jnp.zeros_like(i)), axis=1)
    matrix = jnp.eye(3, dtype=jnp.float32)

    def squared_norms(x):
        return jax.vmap(lambda row: jnp.sum((matrix @ row) ** 2))(x)

    jitted = np.asarray(jax.jit(squared_norms)(x))
    assert jitted[-1] == 2.0**30
    # Every row is fl(i * i) exactly: the identity product and the zeros add no rounding.
    np.testing.assert_array_equal(jitted, np.arange(n, dtype=np.float32) ** 2)


def locked_versions() -> dict[str, str]:
    """{package: version} pinned by requirements.lock for this interpreter and platform."""
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if line[:1].isalnum() and "==" in line:
            requirement = Requirement(line.rstrip(" \\"))
            if requirement.marker is None or requirement.marker.evaluate():
                pins[requirement.name.lower()] = str(requirement.specifier).removeprefix("==")
    return pins


def test_the_recorded_packages_are_installed_at_the_locked_versions():
    locked = locked_versions()
    assert locked["jax"] != "0.10.2" and locked["jaxlib"] != "0.10.2"
    expected = {name: locked[name] for name in versions.PACKAGES}
    assert versions.installed() == expected, "reinstall from requirements.lock: make setup (see README)"
