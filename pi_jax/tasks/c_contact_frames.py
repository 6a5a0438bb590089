"""Capsule-plane contact frames as C MuJoCo makes them, for the tasks that must match it.

With MuJoCo's default pyramidal friction cone the friction forces act along the contact
frame's tangent axes, so two frames rotated about the normal give different forces. C MuJoCo
(`mjc_PlaneCapsule`, then `mju_makeFrame`) takes the first tangent as the capsule's axis
projected onto the plane, however short the projection; MJX's `plane_capsule` (3.17 to 4.2) does too,
but falls back to a fixed world axis whenever the projection is shorter than 0.5, that is,
whenever the capsule stands more than 60 degrees from the plane: an ant's or a hopper's leg
touching the floor. Measured on Ant-v5 in float64 with the Euler integrator, one physics step
from a state with contact differed from C MuJoCo by a median of 0.05 and up to 0.6 in qvel with
MJX's frames, and by 1e-14 with C's (`docs/gymnasium-tasks.md`).

`c_contact_frames()` is a context manager under which MJX traces C's rule: it changes MJX's
table of collision functions only while it is open (`MujocoTask` opens it around its physics),
so brax's tasks, and their committed results, keep MJX's own frames.
"""

from __future__ import annotations

import contextlib
import threading

import jax.numpy as jnp
from mujoco.mjx._src import collision_driver, collision_primitive
from mujoco.mjx._src.collision_types import GeomInfo
from mujoco.mjx._src.types import GeomType

_KEY = (GeomType.PLANE, GeomType.CAPSULE)
_LOCK = threading.RLock()


@collision_primitive.collider(ncon=2)
def plane_capsule(plane: GeomInfo, cap: GeomInfo):
    """Two contacts, one at each end of the capsule, framed as C MuJoCo frames them."""
    n, axis = plane.mat[:, 2], cap.mat[:, 2]
    tangent = axis - n * jnp.dot(n, axis)
    norm = jnp.linalg.norm(tangent)
    # mju_normalize3 of a (numerically) zero vector gives (1, 0, 0)
    b = jnp.where(norm < 1e-7, jnp.array([1.0, 0.0, 0.0]), tangent / jnp.maximum(norm, 1e-7))
    frame = jnp.array([[n, b, jnp.cross(n, b)]])
    segment = axis * cap.size[1]
    collisions = []
    for offset in (segment, -segment):
        dist, pos = collision_primitive._plane_sphere(n, plane.pos, cap.pos + offset, cap.size[0])
        collisions.append((dist[None], pos[None], frame))
    return tuple(jnp.concatenate(parts) for parts in zip(*collisions))


@contextlib.contextmanager
def c_contact_frames():
    """While open, MJX traces capsule-plane contacts with C MuJoCo's frames."""
    table = collision_driver._COLLISION_FUNC
    with _LOCK:
        mjx_own = table[_KEY]
        table[_KEY] = plane_capsule
        try:
            yield
        finally:
            table[_KEY] = mjx_own
