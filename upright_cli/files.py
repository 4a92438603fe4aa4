"""Safe file I/O: the one place the package opens a file to read or write it.

The rules (``docs/design.md`` §Files), each written here once:

- **Regular files only.** A file is opened non-blocking and checked with ``fstat`` before any
  read, so a FIFO, a socket, a device such as /dev/zero or a directory is refused instead of
  hanging the process or reading forever.
- **Links.** A file the user *names* (an arrangement, a log to replay) may be a symbolic link
  to a regular file: naming it is asking for it. A file *found* by walking a directory (a
  report's logs, a campaign's outputs) is opened with ``follow=False``: a link there is
  refused, because the user never asked for what it points at. Nothing is ever *written*
  through a link.
- **Atomic replace.** An output is written to a fresh temporary file beside its name
  (``O_EXCL``, so never through a link) and renamed over the name: a reader sees the old file
  or the new one, never half of one, and an interruption leaves the old one.
- **Never overwrite what upright did not write.** An existing file is replaced only when the
  caller says it is one of ours (a predicate on the path, e.g. "starts with the RRD magic");
  otherwise the write is refused with a message saying how to proceed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from .errors import InputProblem, UprightError

#: Largest input file read [bytes].
MAX_FILE_BYTES = 1 << 20

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def file_kind(mode: int) -> str:
    """What a non-regular file is, for a message ("a FIFO", "a directory", ...)."""
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def _open_fd(path, follow: bool) -> int:
    """A read-only descriptor of the regular file at ``path``; :class:`InputProblem` otherwise."""
    flags = os.O_RDONLY | os.O_NONBLOCK | _CLOEXEC | (0 if follow else _NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if not follow and os.path.islink(path):
            raise InputProblem("is a symbolic link: links found in a directory are not followed") from None
        raise InputProblem(f"cannot read file ({exc.strerror})") from None
    try:
        st = os.fstat(fd)
    except OSError as exc:
        os.close(fd)
        raise InputProblem(f"cannot read file ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputProblem("is a directory, not a file")
        raise InputProblem(f"not a regular file ({file_kind(st.st_mode)} cannot be read)")
    # reads block from here on: a regular file never waits, and O_NONBLOCK only mattered to open
    os.set_blocking(fd, True)
    return fd


@contextlib.contextmanager
def open_regular(path, *, follow: bool = True, same_as: os.stat_result | None = None) -> Iterator[IO[bytes]]:
    """The regular file at ``path`` opened for binary reading, of any size (logs).

    follow=False: a symbolic link at ``path`` is refused. same_as: the ``lstat`` a directory
    walk made of ``path``; the opened file must be that same file (device and inode), so a file
    swapped in since the walk is not read. Raises :class:`InputProblem` (no file name: callers
    add it)."""
    fd = _open_fd(path, follow)
    try:
        if same_as is not None:
            now = os.fstat(fd)
            if (now.st_dev, now.st_ino) != (same_as.st_dev, same_as.st_ino):
                raise InputProblem("replaced while being read")
        f = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with f:
        yield f


def read_bytes(path, *, limit: int = MAX_FILE_BYTES, follow: bool = True) -> bytes:
    """The content of the regular file at ``path``, at most ``limit`` bytes; :class:`InputProblem`
    for anything else (too large, not regular, unreadable)."""
    with open_regular(path, follow=follow) as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            raise InputProblem(f"file is too large ({size} bytes; at most {limit})")
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise InputProblem(f"cannot read file ({exc.strerror})") from None
    if len(data) > limit:  # grew since the fstat
        raise InputProblem(f"file is too large (more than {limit} bytes)")
    return data


def read_text(path, *, limit: int = MAX_FILE_BYTES, follow: bool = True) -> str:
    """The UTF-8 text of the regular file at ``path`` (see :func:`read_bytes`)."""
    data = read_bytes(path, limit=limit, follow=follow)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputProblem(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def target_problem(path, ours: Callable[[Path], bool] | bool = False) -> str | None:
    """Why an output may not be written at ``path`` (None: it may). A symbolic link, a
    directory, a FIFO or a device there is never replaced; an existing regular file only when
    ``ours`` (True, or a predicate on the path) says upright wrote it."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"cannot check it ({exc.strerror})"
    if not stat.S_ISREG(st.st_mode):
        return f"is {file_kind(st.st_mode)}; refusing to write through or replace it (remove it)"
    if ours is True or (callable(ours) and ours(path)):
        return None
    return "exists and was not written by upright; refusing to overwrite it (remove it or choose another name)"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back until the block ends, then handled as they would have been,
    so a set of renames is not cut in two by Ctrl-C. Python runs signal handlers in the main
    thread only: elsewhere the block cannot be interrupted by them and nothing is needed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, object]] = []
    previous = {s: signal.signal(s, lambda signum, frame: caught.append((signum, frame)))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if caught:
            signum, frame = caught[0]
            handler = previous[signum]
            if callable(handler):
                handler(signum, frame)  # Python's default for SIGINT raises KeyboardInterrupt here
            elif handler in (signal.SIG_DFL, None):
                os.kill(os.getpid(), signum)


def write_files(folder, names: list[str], write: Callable[..., None],
                ours: Callable[[Path], bool] | bool = False) -> list[Path]:
    """Write several outputs in ``folder`` at once, atomically each: ``write(*tmp_paths)`` fills
    fresh temporary files (one per name, in ``folder``), then each is renamed over its name.
    Every target is checked (:func:`target_problem`) before anything is written; on any error
    or interruption the temporary files are removed and the old outputs stay; SIGINT and SIGTERM
    are held back during the renames, so an interruption leaves the old set or the new one, not
    a mix. Returns the paths.
    Raises :class:`UprightError` naming the file that may not be written."""
    folder = Path(folder)
    for name in names:
        problem = target_problem(folder / name, ours)
        if problem:
            raise UprightError(f"{folder / name}: {problem}")
    tmps: list[Path] = []
    try:
        for name in names:
            try:
                fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
            except OSError as exc:
                raise UprightError(f"{folder / name}: cannot write ({exc.strerror})") from None
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are ordinary files
            os.close(fd)
            tmps.append(Path(tmp))
        write(*tmps)
        with _signals_held():  # Ctrl-C between two renames would leave half a new set
            for tmp, name in zip(tmps, names):
                os.replace(tmp, folder / name)
    except BaseException:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        raise
    return [folder / n for n in names]


def write_atomic(path, data: bytes | str, ours: Callable[[Path], bool] | bool = False) -> Path:
    """``data`` at ``path`` (text as UTF-8), atomically and durably (fsync before the rename);
    see :func:`write_files` for what may be replaced."""
    path = Path(path)
    payload = data.encode() if isinstance(data, str) else data

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())

    return write_files(path.parent, [path.name], write, ours)[0]


def starts_with(magic: bytes) -> Callable[[Path], bool]:
    """A predicate for ``ours``: the regular file begins with ``magic`` (a format's signature,
    which is how an output upright wrote is told from someone else's file)."""
    def check(path: Path) -> bool:
        try:
            with open_regular(path, follow=False) as f:
                return f.read(len(magic)) == magic
        except InputProblem:
            return False

    return check


def check_output_dir(path, what: str = "output directory", create: bool = True) -> Path:
    """Create the directory ``path`` (and parents) if needed; :class:`UprightError` with a
    one-line message if it cannot be (a file in the way, a read-only filesystem, …).

    create=False: only check, creating nothing, that the nearest existing ancestor is a
    writable directory (so bad input found later leaves no empty directory behind)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UprightError(f"cannot create {what} '{p}': a file of that name is in the way")
    if not create:
        q = p.absolute()
        while not q.exists() and q != q.parent:
            q = q.parent
        if not q.is_dir():
            raise UprightError(f"cannot create {what} '{p}': '{q}' is a file, not a directory")
        if not os.access(q, os.W_OK | os.X_OK):
            raise UprightError(f"cannot create {what} '{p}': '{q}' is not writable")
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UprightError(f"cannot create {what} '{p}': {exc.strerror or exc}") from None
    if not p.is_dir():
        raise UprightError(f"cannot create {what} '{p}': not a directory")
    if not os.access(p, os.W_OK | os.X_OK):
        raise UprightError(f"cannot write to {what} '{p}': permission denied")
    return p



class LockHeld(UprightError):
    """Another process holds the lock (:func:`lock_file`); ``holder`` is the pid it wrote."""

    def __init__(self, path: str, holder: str):
        self.path, self.holder = path, holder
        super().__init__(f"{path}: locked by pid {holder}")

    def __reduce__(self):
        return (type(self), (self.path, self.holder))


def lock_file(path) -> int:
    """An exclusive ``flock`` on the lock file at ``path`` (created if need be, never through a
    link, a regular file), with this process's pid written in it; returns the descriptor that
    holds the lock (closing it, or the process's death, releases it: nothing to clean up).
    Raises :class:`LockHeld` when another process holds it, :class:`UprightError` when the file
    cannot be opened."""
    import fcntl

    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, 0o644)
    except OSError as exc:
        raise UprightError(f"{path}: cannot open the lock file ({exc.strerror})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UprightError(f"{path}: the lock file is not a regular file; remove it")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockHeld(str(path), os.pread(fd, 20, 0).decode(errors="replace").strip() or "unknown") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    except BaseException:
        os.close(fd)
        raise
    return fd
