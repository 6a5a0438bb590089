"""MuJoCo's warnings as Python warnings, instead of lines on stdout and a `MUJOCO_LOG.TXT` file.

Left to itself, MuJoCo prints each warning and appends it to `MUJOCO_LOG.TXT` in the working
folder: loading brax's half_cheetah (its XML's `settotalmass`, deprecated in MuJoCo 4.2) wrote
that file into the user's folder on every run. `route_to_python()` installs a handler, through
MuJoCo's own hook (`mujoco.set_mju_user_warning`), that issues each one as a `MujocoWarning`:
each message is shown once per process, and nothing is written.
A handler the user installed first is left as it is.
"""

from __future__ import annotations

import warnings

import mujoco


class MujocoWarning(RuntimeWarning):
    """A warning from MuJoCo's C library (a model's deprecated attribute, an unstable simulation).

    Not a UserWarning: code that silences a library's UserWarnings around a model load (as
    `pi_jax.tasks.registry` does for brax's notices) would silence MuJoCo's too."""


_ISSUED: set[str] = set()


def issue(message: str) -> None:
    """MuJoCo's warning `message` as a `MujocoWarning`, the first time this process sees it (each
    load of a model warns again, and `warnings.catch_warnings` blocks forget what was shown)."""
    if message not in _ISSUED:
        _ISSUED.add(message)
        warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def route_to_python() -> None:
    """Makes MuJoCo's warnings Python warnings from now on in this process (where no other
    handler is installed); calling it again changes nothing."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(issue)
