"""What software made a run: upright's version and a digest of its own source and data files,
Python's version and the versions of the packages whose numbers end up in a run (the solvers,
the simulator, the kinematics, the linear algebra).

Two machines whose :func:`software` agree compute the same runs bit for bit if their CPUs and
BLAS kernels agree too (:func:`machine`); the version string alone would not show a node running
a different checkout of the same version. Every log records both (metadata ``upright``), and a
Ray campaign refuses to run on a node whose software differs from the driver's
(docs/design.md §Campaigns on a Ray cluster).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import platform
from pathlib import Path

#: Distributions whose versions decide a run's numbers (pip names).
NUMERIC_PACKAGES = ("numpy", "scipy", "pin", "pybullet", "mujoco-core", "piqp", "daqp", "qpsolvers", "clarabel", "osqp", "proxsuite",
                    "example-robot-data")

_PACKAGE = Path(__file__).resolve().parent


def source_digest(root: Path = _PACKAGE) -> str:
    """SHA-256 (first 16 hex digits) of the package's Python files and shipped data (the default
    controller configuration, robots and arrangements), each with its path relative to
    ``root``: any edit to the code or the defaults changes it."""
    h = hashlib.sha256()
    files = sorted(Path(d, f) for d, _, names in os.walk(root, followlinks=True)  # data/ links in a checkout
                   for f in names if Path(f).suffix in (".py", ".yaml", ".urdf") and "__pycache__" not in d)
    for p in files:
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


@functools.lru_cache(maxsize=1)
def software() -> dict[str, str]:
    """{name: version} for Python, upright (``upright`` and ``upright_source``, its digest) and
    :data:`NUMERIC_PACKAGES`; computed once per process."""
    from . import __version__

    out = {"python": platform.python_version(), "upright": __version__, "upright_source": source_digest()}
    out.update({name: _version(name) for name in NUMERIC_PACKAGES})
    return out


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


@functools.lru_cache(maxsize=1)
def machine() -> dict[str, str]:
    """{"cpu": the CPU's model name, "blas": each BLAS library loaded, as "openblas 0.3.30
    SkylakeX" (its name, version and the kernel it chose for this CPU), ";"-separated}.

    Recorded beside :func:`software`, not compared with it: equal software on two CPUs has given
    runs that differ in their last bits, which a closed loop can grow into a different outcome
    (docs/design.md §Campaigns on a Ray cluster), but a cluster of mixed machines is legitimate."""
    from threadpoolctl import threadpool_info

    import numpy  # noqa: F401  (loads numpy's BLAS, and scipy's below, for threadpoolctl to see)
    import scipy.linalg  # noqa: F401

    blas = sorted({" ".join(str(i[k]) for k in ("internal_api", "version", "architecture") if i.get(k))
                   for i in threadpool_info() if i.get("user_api") == "blas"})
    return {"cpu": _cpu_model(), "blas": "; ".join(blas) or "unknown"}


def differences(mine: dict[str, str], theirs: dict[str, str]) -> list[str]:
    """One phrase per entry where two :func:`software` records differ, ``name A here, B there``
    (an entry one side lacks reads ``none``)."""
    return [f"{k} {mine.get(k, 'none')} here, {theirs.get(k, 'none')} there"
            for k in sorted(set(mine) | set(theirs)) if mine.get(k) != theirs.get(k)]
