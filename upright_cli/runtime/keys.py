"""CURVE keys for a robot server on the network (docs/design.md §Runtime, Authentication).

``upright keys DIR`` makes a folder of ZeroMQ certificates (Z85 text files):

- ``server.key`` / ``server.key_secret``: the server's public and secret key;
- ``controller.key`` / ``controller.key_secret``: one controller's;
- ``authorized/``: the public keys of the controllers the server accepts (a copy of
  ``controller.key``; add more there).

The server reads its secret key and ``authorized/``; a controller reads its own secret key and
``server.key``. Copy the controller's two files and ``server.key`` to the controller's machine.
Secret keys are written readable by their owner only, and refused if others can read them.
"""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path
from typing import NamedTuple

from ..errors import UprightError


class ServerKeys(NamedTuple):
    public: bytes
    secret: bytes
    allowed: tuple[bytes, ...]  # the authorized controllers' public keys


class ControllerKeys(NamedTuple):
    public: bytes
    secret: bytes
    server_public: bytes


def make_keys(folder: str | Path) -> list[Path]:
    """Write a server's and a controller's key pairs into ``folder`` (made; it must not hold
    keys already). Returns the files written."""
    import zmq.auth

    folder = Path(folder)
    if (folder / "server.key_secret").exists() or (folder / "controller.key_secret").exists():
        raise UprightError(f"{folder}: keys exist there already (remove them or choose another folder)")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "authorized").mkdir(exist_ok=True)
    written = []
    for name in ("server", "controller"):
        pub, sec = zmq.auth.create_certificates(str(folder), name)
        os.chmod(sec, 0o600)
        written += [Path(pub), Path(sec)]
    shutil.copy(folder / "controller.key", folder / "authorized" / "controller.key")
    written.append(folder / "authorized" / "controller.key")
    return written


def _load(path: Path, secret: bool) -> tuple[bytes, bytes | None]:
    import zmq.auth

    if not path.is_file():
        raise UprightError(f"{path}: no such key file (make keys with `upright keys DIR`)")
    if secret and os.name == "posix" and path.stat().st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise UprightError(f"{path}: a secret key others can read (chmod 600 it)")
    try:
        return zmq.auth.load_certificate(str(path))
    except (ValueError, OSError) as exc:
        raise UprightError(f"{path}: not a ZeroMQ certificate ({exc})") from None


def server_keys(folder: str | Path) -> ServerKeys:
    folder = Path(folder)
    pub, sec = _load(folder / "server.key_secret", secret=True)
    allowed = tuple(_load(p, secret=False)[0] for p in sorted((folder / "authorized").glob("*.key")))
    if not allowed:
        raise UprightError(f"{folder / 'authorized'}: no controller keys (*.key) to accept")
    return ServerKeys(pub, sec, allowed)


def controller_keys(folder: str | Path) -> ControllerKeys:
    folder = Path(folder)
    pub, sec = _load(folder / "controller.key_secret", secret=True)
    server_pub, _ = _load(folder / "server.key", secret=False)
    return ControllerKeys(pub, sec, server_pub)
