"""The LSTM's recurrent loops as one CPU kernel each (`csrc/lstm_cpu.cc`, an XLA FFI call).

On the CPU, XLA runs each step of the LSTM's loops as about 20 small kernels;
the learner re-runs a 64-step sequence forward and backward 320 times per PPO
update. The C++ handlers run each loop as one call. Whether a program uses
them is `pi_jax.models.lstm_path`'s choice (timed per CPU, or
`PI_JAX_LSTM_KERNEL`); this module only builds and calls them.

The library is compiled with the machine's C++ compiler the first time a
process needs it, and cached by `pi_jax.native` (keyed by `build_key`).
Without a C++ compiler `available()` is False, with a warning. The kernel
and the XLA loops (`pi_jax.models.lstm_loops`) agree to about 1e-7, not bit for bit.
"""

from __future__ import annotations

import ctypes
import functools
import subprocess
import threading
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp

from pi_jax import native

SOURCE = Path(__file__).parent / "csrc" / "lstm_cpu.cc"
CXX_FLAGS = (
    "-O3",
    "-march=native",
    "-mprefer-vector-width=512",
    "-fno-trapping-math",  # else GCC leaves the gate loops scalar: it will not if-convert the clamps in exp
    "-std=c++17",
    "-fopenmp-simd",
    "-shared",
    "-fPIC",
)
FORWARD_TARGET = "pi_jax_lstm_forward"
BACKWARD_TARGET = "pi_jax_lstm_backward"
RESIDUALS = 7
"""c_prev, h_prev, i, f, g, o, tanh_c: what the backward loop reads, each [T, B, H]."""


cache_dir = native.cache_dir


@functools.cache
def build_key() -> str:
    """16 hex digits naming this build: the source, the flags, jaxlib's version and the CPU."""
    return native.build_key(SOURCE, CXX_FLAGS)


def _build(compiler: str) -> Path:
    """Compiles the kernel library once per `build_key`; returns its path."""
    library = cache_dir() / f"lstm_cpu_{build_key()}.so"
    return native.build(compiler, SOURCE, library, (*CXX_FLAGS, f"-I{jax.ffi.include_dir()}"))


_BUILD_LOCK = threading.Lock()


def available() -> bool:
    """Whether the kernel is built and registered with XLA (tried once per process)."""
    with _BUILD_LOCK:  # train.py traces init and the chunk on two threads: one builds, one waits
        return _build_and_register()


_REGISTERED: list[ctypes.CDLL] = []
"""The library whose handlers XLA has (kept referenced, so it is never unloaded)."""


def _register(library: ctypes.CDLL) -> None:
    """Registers the two handlers with XLA, once per process: XLA refuses a second registration
    of a target name (e.g. after `forget_choice()` and a build into another cache)."""
    if _REGISTERED:
        return
    for target, symbol in ((FORWARD_TARGET, "PiJaxLstmForward"), (BACKWARD_TARGET, "PiJaxLstmBackward")):
        jax.ffi.register_ffi_target(target, jax.ffi.pycapsule(getattr(library, symbol)), platform="cpu")
    _REGISTERED.append(library)


@functools.cache
def _build_and_register() -> bool:
    compiler = native.compiler()
    if compiler is None:
        warnings.warn("pi_jax: no C++ compiler found, so the LSTM runs as XLA loops (slower on the CPU)", stacklevel=2)
        return False
    try:
        library = ctypes.cdll.LoadLibrary(str(_build(compiler)))
    except subprocess.CalledProcessError as error:
        warnings.warn(f"pi_jax: the LSTM kernel did not compile, so XLA loops are used:\n{error.stderr}", stacklevel=2)
        return False
    except OSError as error:  # e.g. an unwritable cache directory
        warnings.warn(
            f"pi_jax: the LSTM kernel could not be built or loaded ({error}), so XLA loops are used", stacklevel=2
        )
        return False
    _register(library)
    return True


def forget() -> None:
    """Try again at the next `available()`, e.g. with another `$PI_JAX_CACHE_DIR`."""
    _build_and_register.cache_clear()


def recurrent_forward(z_input: jax.Array, hidden_kernel: jax.Array, carry, starts: jax.Array):
    """The forward loop: z_input [T, B, 4H], hidden_kernel [H, 4H], carry (c, h) [B, H], starts [T, B].

    Returns ((c, h) after the last step, hs [T, B, H], residuals): the same as
    `pi_jax.models.lstm_loops.recurrent_forward`, residuals a tuple of `RESIDUALS` arrays [T, B, H].
    """
    c, h = carry
    step_shape = jax.ShapeDtypeStruct(h.shape, jnp.float32)
    sequence_shape = jax.ShapeDtypeStruct((*z_input.shape[:-1], h.shape[-1]), jnp.float32)
    c_last, h_last, hs, *residuals = jax.ffi.ffi_call(
        FORWARD_TARGET,
        (step_shape, step_shape, sequence_shape, *[sequence_shape] * RESIDUALS),
        vmap_method="broadcast_all",
    )(z_input, hidden_kernel, c, h, starts)
    return (c_last, h_last), hs, tuple(residuals)


def recurrent_backward(hidden_kernel: jax.Array, starts: jax.Array, dhs: jax.Array, carry_cotangent, residuals):
    """The backward loop: hidden_kernel [H, 4H], starts [T, B], dhs [T, B, H], carry cotangent (dc, dh) [B, H].

    Returns ((dc, dh) before the first step [B, H], dz [T, B, 4H], the
    gradients of hidden_kernel [H, 4H] and of the bias [4H]).
    """
    dc_last, dh_last = carry_cotangent
    step_shape = jax.ShapeDtypeStruct(dh_last.shape, jnp.float32)
    dz_shape = jax.ShapeDtypeStruct((*dhs.shape[:-1], hidden_kernel.shape[-1]), jnp.float32)
    kernel_shape = jax.ShapeDtypeStruct(hidden_kernel.shape, jnp.float32)
    bias_shape = jax.ShapeDtypeStruct(hidden_kernel.shape[-1:], jnp.float32)
    dc_first, dh_first, dz, d_hidden_kernel, d_bias = jax.ffi.ffi_call(
        BACKWARD_TARGET,
        (step_shape, step_shape, dz_shape, kernel_shape, bias_shape),
        vmap_method="broadcast_all",
    )(hidden_kernel, starts, dhs, dc_last, dh_last, *residuals)
    return (dc_first, dh_first), dz, d_hidden_kernel, d_bias
