"""Campaign runs as Ray tasks (``upright campaign FILE --engine ray [--address ADDR]``;
docs/design.md §Campaigns on a Ray cluster).

Each run is one task (one CPU). Without an address Ray starts a local instance on this
machine's cores (``jobs`` of them); ``auto`` or ``ray://host:port`` joins a running cluster.
No filesystem is shared: the driver's working directory is shipped to the workers (Ray's
``working_dir``, without the campaign's output, version control, virtual environments, build
artefacts and large files: :func:`_excludes`) so that the input files a campaign
names by relative path resolve there as here; a worker simulates into its own temporary file
and returns the finished log's bytes and its summary, and the driver writes the log where a
local run would have (atomically: a file appears only complete). A worker that dies loses only
its run, reported as failed, and since no log was written the next invocation runs it again.
Ctrl-C or SIGTERM cancels every outstanding task and keeps the logs already written.

Results equal the local engine's: every run's seed comes from the campaign (its options),
never from the worker or the timing, and the log records the run's own options and path.
"""

from __future__ import annotations

import logging
import os
import tempfile
import time
from pathlib import Path

from .errors import UprightError
from .sim import SimOptions

#: What ``--engine ray`` says when Ray is missing.
INSTALL_HINT = "--engine ray needs Ray: pip install 'upright-cli[ray]' (or pip install 'ray>=2.9'), or use --engine local"


def import_ray():
    """The ray module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise UprightError(INSTALL_HINT) from None
    return ray


def simulate_remote(options: SimOptions, driver: dict[str, str] | None = None) -> tuple[bytes, dict]:
    """A worker's task: one simulation into a temporary file; (the log's bytes, its summary).

    driver: the driver's :func:`~upright_cli.provenance.software`; a worker whose software
    differs refuses the run (its numbers would not be the driver's).
    """
    from .mpc.solvers import single_blas_thread
    from .provenance import differences, software
    from .sim import run_simulation

    if driver is not None and (diff := differences(software(), driver)):
        import socket

        raise UprightError(f"node {socket.gethostname()} has other software than the driver ({'; '.join(diff)}, "
                           "'there' being the driver): install the same upright and packages on every node")
    single_blas_thread()  # as the local engine's workers: the same numbers, bit for bit
    with tempfile.TemporaryDirectory(prefix="upright-ray-") as tmp:
        log = Path(tmp) / "run.mcap"
        summary = run_simulation(options, write_to=log).as_dict()
        return log.read_bytes(), summary


def _write_atomically(path: Path, data: bytes) -> None:
    """The complete log at ``path``, or nothing there (:func:`upright_cli.files.write_atomic`:
    a temporary file, then one rename; only an older MCAP file there is replaced)."""
    from .files import starts_with, write_atomic
    from .log import MCAP_MAGIC

    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, data, ours=starts_with(MCAP_MAGIC))


#: What is never shipped to Ray's workers, wherever it is in the working directory: version
#: control, build and test artefacts, caches, and upright's own outputs (logs, recordings).
NEVER_SHIPPED = (".git", ".hg", ".svn", "runs", "**/__pycache__", "**/*.pyc", "**/.pytest_cache", "**/.mypy_cache",
                 "**/.ruff_cache", "**/.tox", "**/.nox", "**/node_modules", "**/*.egg-info", "build", "dist",
                 "**/*.mcap", "**/*.rrd", "**/.ipynb_checkpoints")
#: Names of virtual environments (also any directory holding a ``pyvenv.cfg``).
VENV_NAMES = (".venv", "venv", ".env", ".conda")
#: Largest file shipped [bytes]: a campaign's inputs are YAML files and robot meshes, far below
#: it; anything larger (a data set, a recording, a core dump) would only slow Ray's upload.
MAX_SHIPPED_BYTES = 20 << 20
#: Directories walked at most, looking for virtual environments and large files (a working
#: directory with more is shipped with the fixed exclusions only).
MAX_WALKED = 20_000


def _excludes(out_dirs: set[Path], root: Path | None = None) -> list[str]:
    """working_dir exclusions (gitignore-style, relative to ``root``, the working directory by
    default): :data:`NEVER_SHIPPED`; every virtual environment (a directory named as in
    :data:`VENV_NAMES` or holding ``pyvenv.cfg``: it holds a Python installation, hundreds of
    MB that made Ray's set-up fail with RuntimeEnvSetupError); every file over
    :data:`MAX_SHIPPED_BYTES`; and the campaign's output folders. The walk follows no links."""
    root = (root or Path.cwd()).resolve()
    out = set(NEVER_SHIPPED) | {f"**/{name}" for name in VENV_NAMES}
    for d in out_dirs:
        try:
            out.add(str(d.resolve().relative_to(root)))
        except ValueError:  # outside the working directory: not shipped anyway
            pass
    skip = {".git", ".hg", ".svn", "__pycache__", "node_modules", *VENV_NAMES}
    walked = 0
    for folder, dirs, files in os.walk(root):
        walked += 1
        if walked > MAX_WALKED:
            break
        here = Path(folder)
        rel = here.relative_to(root)
        if "pyvenv.cfg" in files and here != root:
            out.add(rel.as_posix())
            dirs.clear()
            continue
        dirs[:] = [d for d in dirs if d not in skip and not d.endswith(".egg-info")]
        for name in files:
            try:
                st = os.lstat(here / name)
            except OSError:
                continue
            if st.st_size > MAX_SHIPPED_BYTES:
                out.add((rel / name).as_posix())
    return sorted(out)


def run_ray(todo, done, failed, jobs: int | None, address: str | None, on_started=None) -> None:
    """Run the CampaignRuns ``todo`` as Ray tasks (see the module docstring), calling
    ``done(run, summary)`` once a run's log is written and ``failed(run, why)`` for a run that
    did not finish; raises KeyboardInterrupt after cancelling on Ctrl-C (or SIGTERM, which the
    caller, :func:`upright_cli.campaign.run_campaign`, turns into one)."""
    import signal

    ray = import_ray()
    env = {"working_dir": str(Path.cwd()), "excludes": _excludes({r.log.parent for r in todo})}
    kwargs = dict(runtime_env=env, include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address is None:
        kwargs["num_cpus"] = max(1, jobs or os.cpu_count() or 1)
    else:
        kwargs["address"] = address
    t0 = time.perf_counter()
    logging.getLogger("ray").setLevel(logging.ERROR)  # its notes on packaging are not the user's business
    try:
        ray.init(**kwargs)
    except Exception as exc:  # a wrong address, a cluster that is not there
        raise UprightError(f"cannot start or reach Ray{f' at {address}' if address else ''}: "
                           f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
    if on_started:  # how long Ray took to come up [s], and the CPUs it has
        on_started(time.perf_counter() - t0, int(ray.cluster_resources().get("CPU", 0)))

    from .provenance import software

    task = ray.remote(num_cpus=1, max_retries=0)(simulate_remote)
    pending = {}
    try:
        driver = ray.put(software())
        pending = {task.remote(run.options, driver): run for run in todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                run = pending.pop(ref)
                try:
                    data, summary = ray.get(ref)
                except Exception as exc:  # the run's own error, or its worker died: that run alone
                    cause = getattr(exc, "cause", None) or exc
                    failed(run, f"{type(cause).__name__}: {cause}".splitlines()[0])
                    continue
                if summary.get("interrupted"):  # its worker was stopped: nothing to keep
                    failed(run, "interrupted on its worker")
                    continue
                _write_atomically(run.log, data)
                done(run, summary)
    except KeyboardInterrupt:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not leave tasks behind
        try:
            for ref in pending:
                ray.cancel(ref, force=True)
        finally:
            signal.signal(signal.SIGINT, previous)
        raise
    finally:
        ray.shutdown()
