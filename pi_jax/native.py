"""pi_jax's C++ libraries (XLA FFI handlers), compiled with the machine's compiler on first use.

Each library is built once per build key (its source, compiler flags, jaxlib's version, the CPU
and whatever else the caller names) and cached under `$PI_JAX_CACHE_DIR` (default
`~/.cache/pi_jax`), so a copy is never used on a machine or a stack it was not built for. The
LSTM kernel (`pi_jax.models.lstm_kernel`) and the C MuJoCo physics (`pi_jax.tasks.c_physics`)
are built here.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path


def cpu_signature() -> str:
    """The CPU's model name and flags (a library built with -march=native runs on that CPU only)."""
    try:
        with open("/proc/cpuinfo") as f:
            lines = [line for line in f if line.startswith(("model name", "flags"))]
        return "".join(sorted(set(lines)))
    except OSError:
        return os.uname().machine


def cache_dir() -> Path:
    """Where built libraries (and `lstm_path`'s timings) are kept."""
    if "PI_JAX_CACHE_DIR" in os.environ:
        return Path(os.environ["PI_JAX_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pi_jax"


def build_key(source: Path, flags: Sequence[str], *extra: str) -> str:
    """16 hex digits naming a build: the source, the flags, jaxlib's version, the CPU, `extra`."""
    import jaxlib

    parts = [source.read_text(), *flags, jaxlib.__version__, cpu_signature(), *extra]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:16]


def compiler() -> str | None:
    """The C++ compiler: `$CXX`, else g++ or c++ on the PATH; None without one."""
    return os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")


def build(compiler: str, source: Path, library: Path, flags: Sequence[str], link: Sequence[str] = ()) -> Path:
    """Compiles `source` into `library` unless it exists, linking `link` (libraries, after the
    source); returns its path. Raises `subprocess.CalledProcessError` (with the compiler's stderr)
    when the source does not compile."""
    if library.exists():
        return library
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        built = Path(tmp) / library.name
        command = [compiler, *flags, str(source), *link, "-o", str(built)]
        subprocess.run(command, check=True, capture_output=True, text=True)
        os.replace(built, library)  # atomic: a concurrent build never sees half a file
    return library
