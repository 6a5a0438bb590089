"""Known, harmless messages of pi_jax's dependencies, dropped at their source.

Importing this module (before brax) imports mujoco.mjx without the two lines its probe for
the Warp GPU backend prints. (The other known message, one XLA log line, is dropped by
`pi_jax.console.stderr_filter`, which the commands install through `pi_jax.setup()`.)

At import, mujoco-mjx tries `import warp` and prints

    Failed to import warp: No module named 'warp'
    Failed to import mujoco_warp: No module named 'warp'

to stdout when it is absent, which is the normal case (Warp is an optional GPU
backend that pi_jax does not use). Only those two lines are dropped;
anything else the import prints is passed on, so a Warp that is installed but
broken still says so.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys

_WARP_ABSENT = re.compile(r"Failed to import (warp|mujoco_warp): No module named 'warp'\n?")


def without_warp_probe(text: str) -> str:
    """`text` less the lines of mujoco-mjx's probe for an absent Warp."""
    return "".join(line for line in text.splitlines(keepends=True) if not _WARP_ABSENT.fullmatch(line))


def _import_mjx() -> None:
    if "mujoco.mjx.warp" in sys.modules:
        return
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            import mujoco.mjx  # noqa: F401
    finally:
        sys.stdout.write(without_warp_probe(printed.getvalue()))


_import_mjx()
