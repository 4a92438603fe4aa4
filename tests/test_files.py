"""Safe file I/O (upright_cli/files.py): regular files only, links refused where found in a
directory, atomic replacement, and never overwriting a file upright did not write."""

import os

import pytest

from test_bad_input import within
from upright_cli.errors import InputProblem, UprightError
from upright_cli.files import (MAX_FILE_BYTES, open_regular, read_text, starts_with, target_problem,
                               write_atomic, write_files)


# ---- reading -------------------------------------------------------------------------------------


def _problem(path) -> str:
    with pytest.raises(InputProblem) as info:
        read_text(path)
    return info.value.problem


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "x.yaml"
    os.mkfifo(fifo)
    # opening a FIFO for reading blocks without O_NONBLOCK: guarded, not timed
    assert "not a regular file" in within(60, lambda: _problem(fifo))


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_a_device_is_refused():
    assert "not a regular file" in _problem("/dev/zero")


def test_directory_missing_large_and_non_utf8_files(tmp_path):
    assert "directory" in _problem(tmp_path)
    assert "No such file" in _problem(tmp_path / "missing.yaml")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    assert "too large" in _problem(big)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    assert _problem(latin) == "not UTF-8 text (byte 0xe9 at offset 9)"
    ok = tmp_path / "ok.yaml"
    ok.write_text("name: caf\u00e9\n", encoding="utf-8")
    assert read_text(ok) == "name: caf\u00e9\n"


def test_a_named_link_is_followed_a_found_one_is_not(tmp_path):
    real = tmp_path / "real.yaml"
    real.write_text("a: 1\n")
    link = tmp_path / "link.yaml"
    link.symlink_to(real)
    assert read_text(link) == "a: 1\n"
    with pytest.raises(InputProblem, match="symbolic link"):
        read_text(link, follow=False)


def test_a_file_swapped_since_the_walk_is_not_read(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    a.write_bytes(b"first")
    b.write_bytes(b"second")
    seen = os.lstat(a)
    os.replace(b, a)  # another inode now holds the name
    with pytest.raises(InputProblem, match="replaced"):
        with open_regular(a, follow=False, same_as=seen):
            pass
    with open_regular(a, follow=False, same_as=os.lstat(a)) as f:
        assert f.read() == b"second"


# ---- writing -------------------------------------------------------------------------------------


def test_write_atomic_never_writes_through_a_link(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = tmp_path / "out.rrd"
    link.symlink_to(victim)
    with pytest.raises(UprightError, match="out.rrd: is a symbolic link"):
        write_atomic(link, b"new", ours=True)
    assert victim.read_text() == "keep me" and link.is_symlink()


def test_an_existing_file_is_replaced_only_when_it_is_ours(tmp_path):
    f = tmp_path / "out.rrd"
    f.write_bytes(b"someone's notes")
    with pytest.raises(UprightError, match="not written by upright"):
        write_atomic(f, b"RRF2 new", ours=starts_with(b"RRF2"))
    assert f.read_bytes() == b"someone's notes"
    f.write_bytes(b"RRF2 old")
    write_atomic(f, b"RRF2 new", ours=starts_with(b"RRF2"))
    assert f.read_bytes() == b"RRF2 new"
    assert target_problem(tmp_path / "missing") is None
    assert "directory" in target_problem(tmp_path)


def test_an_interrupted_write_leaves_the_old_files_and_no_temporaries(tmp_path):
    (tmp_path / "a.csv").write_text("old a")
    (tmp_path / "b.html").write_text("old b")

    def write(ta, tb):
        ta.write_text("new a")
        raise KeyboardInterrupt  # Ctrl-C between the two outputs

    with pytest.raises(KeyboardInterrupt):
        write_files(tmp_path, ["a.csv", "b.html"], write, ours=True)
    assert (tmp_path / "a.csv").read_text() == "old a" and (tmp_path / "b.html").read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.html"]


@pytest.mark.parametrize("taker", ["main thread", "other thread"])
def test_ctrl_c_during_the_renames_leaves_the_whole_new_set(tmp_path, monkeypatch, taker):
    """SIGINT arriving after the first of three renames: it takes effect once all three are
    done, so the folder holds the new set, not the first new file beside two old ones. The
    signal is taken by the main thread, or by another thread (as the kernel may choose for a
    process-directed signal), whose C-level handler only flags it for the main thread.

    Deterministic on a loaded machine: the signal is sent to one thread (raise_signal to the
    caller itself, pthread_kill to the other), and for the other thread the rename waits for the
    byte Python's C handler writes to the wakeup fd, so the signal is flagged before the next
    rename whatever the scheduler does. The handler and mask are set here, not inherited from
    whatever ran before in this process."""
    import select
    import signal
    import threading

    handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    blocked = signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # the thread below inherits the mask
    r, w = os.pipe()
    os.set_blocking(w, False)
    wakeup = signal.set_wakeup_fd(w)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()

    for n in "abc":
        (tmp_path / f"{n}.txt").write_text(f"old {n}")
    real = os.replace
    renamed = []

    def replace(src, dst):
        real(src, dst)
        renamed.append(os.path.basename(dst))
        if len(renamed) == 1:
            if taker == "main thread":
                signal.raise_signal(signal.SIGINT)  # delivered to this thread before it returns
            else:
                signal.pthread_kill(other.ident, signal.SIGINT)
                ready, _, _ = select.select([r], [], [], 30.0)
                assert ready and os.read(r, 16) == bytes([signal.SIGINT])  # the C handler ran

    monkeypatch.setattr(os, "replace", replace)

    def write(*tmps):
        for t, n in zip(tmps, "abc"):
            t.write_text(f"new {n}")

    try:
        with pytest.raises(KeyboardInterrupt):
            write_files(tmp_path, ["a.txt", "b.txt", "c.txt"], write, ours=True)
    finally:
        stop.set()
        signal.set_wakeup_fd(wakeup)
        os.close(r)
        os.close(w)
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        signal.signal(signal.SIGINT, handler)
    assert renamed == ["a.txt", "b.txt", "c.txt"]
    assert [(tmp_path / f"{n}.txt").read_text() for n in "abc"] == ["new a", "new b", "new c"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt", "c.txt"]


def test_outputs_get_ordinary_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        p = write_atomic(tmp_path / "x.csv", "a,b\n")
    finally:
        os.umask(mask)
    assert (p.stat().st_mode & 0o777) == 0o644 and p.read_text() == "a,b\n"


def test_a_lock_is_held_once_and_names_its_holder(tmp_path):
    import pickle

    from upright_cli.files import LockHeld, lock_file

    path = tmp_path / ".lock"
    fd = lock_file(path)
    try:
        with pytest.raises(LockHeld) as held:  # a second open file description: refused, not waiting
            lock_file(path)
        assert held.value.holder == str(os.getpid())
        back = pickle.loads(pickle.dumps(held.value))
        assert (back.path, back.holder) == (str(path), str(os.getpid()))
    finally:
        os.close(fd)
    os.close(lock_file(path))  # released with its descriptor
    link = tmp_path / "link.lock"
    link.symlink_to(tmp_path / "elsewhere")
    with pytest.raises(UprightError, match="cannot open the lock file"):
        lock_file(link)
    assert not (tmp_path / "elsewhere").exists()
