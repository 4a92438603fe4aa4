"""Silence C-level writes to stdout while importing a noisy extension (PyBullet prints its build
time on import), so stdout carries only the command's data (``--json``)."""

import contextlib
import os
import sys


@contextlib.contextmanager
def c_stdout_to_stderr():
    """Point file descriptor 1 at stderr for the duration (Python's sys.stdout is untouched)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # captured stdout (tests): nothing to redirect
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        os.dup2(sys.stderr.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def import_pybullet():
    """``import pybullet`` without its banner on stdout."""
    with c_stdout_to_stderr():
        import pybullet
    return pybullet
