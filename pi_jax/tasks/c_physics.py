"""A `MujocoTask` on C MuJoCo: its env step and reset through MuJoCo's batch API, inside the program.

`CPhysics(task)` has a brax env's `reset(key)` and `step(state, action)`, for one environment
(callers vmap), and steps exactly as Gymnasium's `MujocoEnv` does: `ctrl = action`, `mj_step`
frame-skip times, then `mj_rnePostConstraint` where the task reads contact forces, on the task's
own model (Humanoid-v5 keeps its PGS solver, which MJX lacks). The task's observation, reward
terms, health check, reset distribution and time limit are the ones MJX uses: its methods read
the same fields (`qpos`, `qvel` and its `derived_fields`) from `CData` as from MJX's `Data`.

Each step is one XLA FFI call (`csrc/mujoco_batch.cc`) over every environment of the call (the
leading axes: environments, seeds under vmap), which runs MuJoCo's batch API on `threads` threads.
A simulation's state is its `mjSTATE_INTEGRATION` row, float64, carried in the program as twice
as many uint32 (`CData.rows`), so the training state, and every checkpoint of it, holds the
physics bit for bit, and nothing stays in the library between calls: resume is bitwise, and so
is a run at any thread count. The fields the task reads come out of each call in float32.

The library is built on first use with the machine's C++ compiler against the installed
MuJoCo's headers and library (`pi_jax.native`).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import subprocess
import threading
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from flax import struct

from pi_jax import native
from pi_jax.config import ConfigError
from pi_jax.process import usable_cores
from pi_jax.tasks.mujoco_task import MujocoTask

SOURCE = Path(__file__).parent / "csrc" / "mujoco_batch.cc"
CXX_FLAGS = ("-O2", "-std=c++17", "-shared", "-fPIC")
STEP_TARGET = "pi_jax_mujoco_step"
RESET_TARGET = "pi_jax_mujoco_reset"
ALWAYS_READ = ("qpos", "qvel")
"""The fields every call gives out, besides a task's `derived_fields`."""


@struct.dataclass
class CData:
    """One environment's physics on C MuJoCo: its state row and the fields its task reads.

    `rows` is the `mjSTATE_INTEGRATION` row (float64 [nstate]) as uint32 [2 * nstate]; the
    fields (`data.qpos`, `data.xpos`, ...) are float32 with MjData's shapes, as of the end of the
    last call: after a step, `qpos` and `qvel` at the new state and the derived fields one substep
    behind it, as `mj_step` leaves MjData (and MJX its `Data`).
    """

    rows: jax.Array
    fields: dict[str, jax.Array]

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("rows", "fields"):
            raise AttributeError(name)
        fields = object.__getattribute__(self, "fields")
        if name not in fields:
            raise AttributeError(
                f"the task reads data.{name}, which C MuJoCo gives out only where the task lists it in "
                f"its derived_fields (it lists {', '.join(f for f in fields if f not in ALWAYS_READ) or 'none'})"
            )
        return fields[name]


def rows_as_float64(rows: np.ndarray) -> np.ndarray:
    """uint32 [..., 2 * nstate] (as `CData.rows` holds them) -> float64 [..., nstate]."""
    return np.ascontiguousarray(rows, np.uint32).view(np.float64)


def rows_as_uint32(state: np.ndarray) -> np.ndarray:
    """float64 [..., nstate] (`mj_getState(..., mjSTATE_INTEGRATION)`) -> uint32 [..., 2 * nstate]."""
    return np.ascontiguousarray(state, np.float64).view(np.uint32)


def default_threads() -> int:
    """The batch's threads per call: the process's cores shared among its devices (XLA runs the
    devices' calls at the same time), at least one."""
    return max(1, usable_cores() // jax.local_device_count())


class CPhysics:
    """`task` (a `MujocoTask`) stepped by C MuJoCo; a brax env's interface, the rest the task's."""

    def __init__(self, task: MujocoTask, threads: int | None = None):
        if not isinstance(task, MujocoTask):
            raise ConfigError(
                f"physics 'mujoco' steps MuJoCo XML tasks (pi_jax.tasks.MujocoTask); "
                f"{type(task).__name__} is not one: use physics: mjx"
            )
        threads = default_threads() if threads is None else threads
        if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
            raise ConfigError(f"physics_threads must be a positive integer, got {threads!r}")
        self.task = task
        self.threads = threads
        model = task.mj_model
        self.nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION)
        data = mujoco.MjData(model)
        self.field_shapes = {name: getattr(data, name).shape for name in (*ALWAYS_READ, *task.derived_fields)}
        self.key = _register(model, task._n_frames, task.reads_contact_forces, threads, tuple(self.field_shapes))

    def __getattr__(self, name: str):  # dt, sys, action_size, time_limit, ...: the task's
        if name == "task":
            raise AttributeError(name)
        return getattr(self.task, name)

    def _call(self, target: str, *args: jax.Array) -> CData:
        leading = args[0].shape[:-1]
        shapes = [jax.ShapeDtypeStruct((*leading, 2 * self.nstate), jnp.uint32)]
        shapes += [jax.ShapeDtypeStruct((*leading, int(np.prod(s))), jnp.float32) for s in self.field_shapes.values()]
        rows, *flat = jax.ffi.ffi_call(target, shapes, vmap_method="broadcast_all")(*args, task=np.uint64(self.key))
        fields = {name: f.reshape(*leading, *shape) for (name, shape), f in zip(self.field_shapes.items(), flat)}
        return CData(rows=rows, fields=fields)

    def reset(self, rng: jax.Array) -> State:
        qpos, qvel = self.task.initial_state(rng)
        data = self._call(RESET_TARGET, jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32))
        return self.task.first_state(data)

    def step(self, state: State, action: jax.Array) -> State:
        before = state.pipeline_state
        after = self._call(STEP_TARGET, before.rows, jnp.asarray(action, jnp.float32))
        return self.task.next_state(state, before, after, action)


# ------------------------------------------------------------ the library


def mujoco_dir() -> Path:
    """The installed mujoco package: its headers (include/) and libmujoco.so."""
    return Path(mujoco.__file__).parent


def _library_file() -> Path:
    found = sorted(mujoco_dir().glob("libmujoco.so*"))
    if not found:
        raise ConfigError(f"physics 'mujoco': the mujoco package has no libmujoco.so in {mujoco_dir()}")
    return found[0]


@functools.cache
def build_key() -> str:
    return native.build_key(SOURCE, CXX_FLAGS, mujoco.__version__, str(_library_file()))


_LOCK = threading.Lock()


@functools.cache
def _loaded() -> ctypes.CDLL:
    compiler = native.compiler()
    if compiler is None:
        raise ConfigError(
            "physics 'mujoco' needs a C++ compiler to build its library (none found: set CXX); use physics: mjx"
        )
    library_file = _library_file()
    include = [f"-I{jax.ffi.include_dir()}", f"-I{mujoco_dir() / 'include'}"]
    link = [f"-L{library_file.parent}", f"-l:{library_file.name}", f"-Wl,-rpath,{library_file.parent}"]
    try:
        path = native.build(
            compiler, SOURCE, native.cache_dir() / f"mujoco_batch_{build_key()}.so", (*CXX_FLAGS, *include), link
        )
    except subprocess.CalledProcessError as error:
        raise ConfigError(f"physics 'mujoco': its library did not compile: {error.stderr.strip()}") from None
    library = ctypes.cdll.LoadLibrary(str(path))
    library.PiJaxMujocoRegister.restype = ctypes.c_int
    library.PiJaxMujocoRegister.argtypes = [
        ctypes.c_uint64,
        ctypes.c_void_p,
        ctypes.c_int64,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_char_p,
        ctypes.c_int,
    ]
    for target, symbol in ((STEP_TARGET, "PiJaxMujocoStep"), (RESET_TARGET, "PiJaxMujocoReset")):
        jax.ffi.register_ffi_target(target, jax.ffi.pycapsule(getattr(library, symbol)), platform="cpu")
    return library


def _register(model: mujoco.MjModel, frame_skip: int, rne_post_constraint: bool, threads: int, fields) -> int:
    """Registers a task with the library; returns its key (the same for the same model and
    settings in every process, so a compiled program cached on disk finds its task)."""
    buffer = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    settings = f"{frame_skip},{int(rne_post_constraint)},{threads},{','.join(fields)}"
    digest = hashlib.sha256(buffer.tobytes() + settings.encode()).digest()
    key = int.from_bytes(digest[:8], "little") >> 1  # 63 bits: MLIR holds no larger uint64 attribute
    error = ctypes.create_string_buffer(1000)
    with _LOCK:
        library = _loaded()
        failed = library.PiJaxMujocoRegister(
            key,
            buffer.ctypes.data,
            buffer.size,
            frame_skip,
            int(rne_post_constraint),
            threads,
            ",".join(fields).encode(),
            error,
            len(error),
        )
    if failed:
        raise ConfigError(f"physics 'mujoco': {error.value.decode()}")
    return key
