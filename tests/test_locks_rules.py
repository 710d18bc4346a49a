"""The output-folder lock's rules (nprcli.locks, docs/security.md), without rendering:
one writer per folder, shards together, a killed run's lock taken over, the nesting of
trees, the registry of trees in use, and the pid-file fallback where there is no flock."""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from nprcli import locks
from nprcli.errors import OutputError
from nprcli.locks import LOCK_NAME, FolderLock, registered_trees, shards_in_use


@pytest.fixture(autouse=True)
def _own_registry(tmp_path, monkeypatch):
    """Each test its own registry of trees in use."""
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "run"))
    (tmp_path / "run").mkdir(mode=0o700)


def _note(folder) -> dict:
    return json.loads((folder / LOCK_NAME).read_text())


def _hold(path):
    """An open file holding a flock on ``path`` (as another run would)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# ------------------------------------------------------------------------- one writer

def test_a_lock_notes_its_holder_and_is_gone_when_released(tmp_path):
    out = tmp_path / "a" / "b"
    with FolderLock(out, purpose="npr batch", tree=True) as lock:
        assert lock.fd is not None and out.is_dir()
        note = _note(out)
        assert note["pid"] == os.getpid() and note["host"] == socket.gethostname()
        assert note["purpose"] == "npr batch" and note["tree"] is True
        assert time.strptime(note["since"], "%Y-%m-%d %H:%M:%S")
    assert lock.fd is None and not (out / LOCK_NAME).exists()
    lock.release()                                              # twice: nothing more to do


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    with FolderLock(tmp_path, purpose="npr render"):
        since = _note(tmp_path)["since"]
        with pytest.raises(OutputError) as e:
            FolderLock(tmp_path).acquire()
        assert e.value.what == (f"output folder {tmp_path} is in use by pid {os.getpid()} on "
                                f"{socket.gethostname()} (npr render, since {since})")
        assert e.value.where == str(tmp_path / LOCK_NAME)
        assert e.value.hint == ("wait for that run to finish or write somewhere else (-o); a lock left by a "
                                "killed run is taken over by the next run")
        with pytest.raises(OutputError):
            FolderLock(tmp_path, shared=True).acquire()         # a shard does not join a single run
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_busy_lock_is_waited_for(tmp_path):
    first = FolderLock(tmp_path).acquire()
    threading.Timer(0.3, first.release).start()
    t0 = time.monotonic()
    with FolderLock(tmp_path, wait=5.0):
        assert 0.2 < time.monotonic() - t0 < 4.0
    first = FolderLock(tmp_path).acquire()
    t0 = time.monotonic()
    with pytest.raises(OutputError):
        FolderLock(tmp_path, wait=0.3).acquire()
    assert time.monotonic() - t0 >= 0.3
    first.release()


def test_a_killed_runs_lock_file_is_taken_over(tmp_path):
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": _dead_pid(), "host": "elsewhere", "purpose": "x"}))
    with FolderLock(tmp_path, purpose="npr render"):
        assert _note(tmp_path)["purpose"] == "npr render"       # its note replaced, not appended to
    assert not (tmp_path / LOCK_NAME).exists()


def test_shards_share_the_folder_and_the_last_one_removes_the_lock(tmp_path):
    a = FolderLock(tmp_path, shared=True, purpose="shard a").acquire()
    b = FolderLock(tmp_path, shared=True, purpose="shard b").acquire()
    assert _note(tmp_path)["purpose"] == "shard a"              # the first shard's note stays
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path).acquire()
    assert "(shard a" in e.value.what
    a.release()
    assert (tmp_path / LOCK_NAME).exists()                      # b still holds it
    b.release()
    assert not (tmp_path / LOCK_NAME).exists()


def test_release_leaves_a_lock_file_that_is_no_longer_its_own(tmp_path):
    lock = FolderLock(tmp_path).acquire()
    os.unlink(tmp_path / LOCK_NAME)
    (tmp_path / LOCK_NAME).write_text("{}")                     # another run's, made since
    lock.release()
    assert (tmp_path / LOCK_NAME).read_text() == "{}"


def test_a_lock_file_removed_under_a_waiting_run_is_made_afresh(tmp_path):
    """The holder removes the file as it lets go: the run that was waiting on the old file
    locks the new one, so two runs never hold two files of the same name."""
    first = FolderLock(tmp_path).acquire()
    threading.Timer(0.2, first.release).start()
    with FolderLock(tmp_path, wait=5.0) as second:
        assert second._same(second.fd)
        with pytest.raises(OutputError):
            FolderLock(tmp_path).acquire()


def test_a_folder_that_cannot_be_made_is_an_output_error(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path / "file" / "out").acquire()
    assert "create the output folder" in e.value.what


# ------------------------------------------------------------------------- trees

def test_a_folder_inside_a_tree_in_use_is_refused(tmp_path):
    with FolderLock(tmp_path / "root", purpose="npr batch", tree=True):
        for inner in (tmp_path / "root" / "x", tmp_path / "root" / "x" / "y"):
            with pytest.raises(OutputError) as e:
                FolderLock(inner).acquire()
            assert e.value.what.startswith(f"output folder {inner} lies inside {tmp_path / 'root'}, which pid ")
            assert "npr batch" in e.value.what and e.value.where == str(tmp_path / "root" / LOCK_NAME)
            assert not (inner / LOCK_NAME).exists()                  # let go again
            assert e.value.hint == ("one run's output folder may not lie inside or above another's: wait "
                                    "for that run to finish or write somewhere else (-o)")
        with FolderLock(tmp_path / "beside"):
            pass
        with FolderLock(tmp_path / "root" / "x", name=f"{LOCK_NAME}.shard-1-of-2"):
            pass                                                    # another name: not checked


def test_a_folder_inside_a_registered_tree_is_refused_without_its_lock_file(tmp_path):
    """The registry of trees in use catches a folder inside a tree whose lock file the walk
    up cannot see (removed under it, or unreadable)."""
    with FolderLock(tmp_path / "root", purpose="npr batch", tree=True):
        os.unlink(tmp_path / "root" / LOCK_NAME)
        inner = tmp_path / "root" / "x"
        for tree in (False, True):
            with pytest.raises(OutputError) as e:
                FolderLock(inner, tree=tree).acquire()
            assert e.value.what.startswith(f"output folder {inner} lies inside {tmp_path / 'root'}, which ")


def test_a_folder_inside_a_plain_lock_is_free(tmp_path):
    with FolderLock(tmp_path / "root", purpose="npr render"):
        with FolderLock(tmp_path / "root" / "x", tree=True):
            pass


def test_a_tree_above_a_tree_in_use_is_refused(tmp_path):
    inner = tmp_path / "root" / "x"
    with FolderLock(inner, purpose="npr batch", tree=True):
        with pytest.raises(OutputError) as e:
            FolderLock(tmp_path / "root", tree=True).acquire()
        assert e.value.what.startswith(f"output folder {tmp_path / 'root'} holds {inner}, which pid ")
        with FolderLock(tmp_path / "root"):                        # not a tree: only its own folder
            pass
        with FolderLock(tmp_path / "other", tree=True):
            pass
    with FolderLock(tmp_path / "root", tree=True):                  # released: registered no more
        pass


def test_a_tree_lock_is_registered_while_held(tmp_path):
    reg = tmp_path / "run" / "npr-locks"
    with FolderLock(tmp_path / "root", tree=True):
        assert registered_trees(reg) == [(tmp_path / "root").resolve()]
        with FolderLock(tmp_path / "root2", tree=True, shared=True), \
                FolderLock(tmp_path / "root2", tree=True, shared=True):
            assert len(registered_trees(reg)) == 2
        assert registered_trees(reg) == [(tmp_path / "root").resolve()]
    assert registered_trees(reg) == [] and os.listdir(reg) == []


def test_registered_trees_forgets_entries_no_one_holds(tmp_path):
    reg = tmp_path / "reg"
    reg.mkdir()
    (reg / "dead").write_text(str(tmp_path / "old"))
    (reg / "empty").write_text("")
    held = _hold(reg / "live")
    os.pwrite(held, str(tmp_path / "new").encode(), 0)
    empty_held = _hold(reg / "empty")
    (reg / "sub").mkdir()
    try:
        assert registered_trees(reg) == [tmp_path / "new"]
        assert sorted(os.listdir(reg)) == ["empty", "live", "sub"]
        assert registered_trees(reg, skip="live") == []
    finally:
        os.close(held)
        os.close(empty_held)
    assert registered_trees(tmp_path / "missing") == []


def test_registered_trees_reads_past_its_skip_and_what_is_no_entry(tmp_path):
    """Every held entry but ``skip`` is listed, whatever sorts before it: the skipped one,
    a folder or a link in the registry (not entries), an entry that is not UTF-8."""
    reg = tmp_path / "reg"
    reg.mkdir()
    (reg / "0-folder").mkdir()
    os.symlink(tmp_path / "elsewhere", reg / "1-link")
    fds = [_hold(reg / name) for name in ("2-own", "3-bytes", "4-other")]
    os.pwrite(fds[0], str(tmp_path / "own").encode(), 0)
    os.pwrite(fds[1], b"/tree-\xff", 0)
    os.pwrite(fds[2], str(tmp_path / "other").encode(), 0)
    try:
        assert registered_trees(reg, skip="2-own") == [Path("/tree-\ufffd"), tmp_path / "other"]
    finally:
        for fd in fds:
            os.close(fd)


def test_a_lock_by_default_refuses_at_once_naming_npr(tmp_path):
    with FolderLock(tmp_path):
        assert _note(tmp_path)["purpose"] == "npr"
        start = time.monotonic()
        with pytest.raises(OutputError):
            FolderLock(tmp_path).acquire()
        assert time.monotonic() - start < 0.5


def test_shards_of_another_count_are_those_held(tmp_path):
    held = [_hold(tmp_path / f"{LOCK_NAME}.shard-{k}") for k in ("1-of-2", "2-of-3", "1-of-3")]
    (tmp_path / f"{LOCK_NAME}.shard-3-of-4").write_text("")      # a killed shard's: not held
    os.symlink(tmp_path / "x", tmp_path / f"{LOCK_NAME}.shard-0-of-9")   # not a lock file: passed over
    (tmp_path / "other-1-of-5").write_text("")
    try:
        assert shards_in_use(tmp_path, 2) == [f"{LOCK_NAME}.shard-1-of-3", f"{LOCK_NAME}.shard-2-of-3"]
        assert shards_in_use(tmp_path, 3) == [f"{LOCK_NAME}.shard-1-of-2"]
        assert shards_in_use(tmp_path, 12) == [f"{LOCK_NAME}.shard-1-of-2", f"{LOCK_NAME}.shard-1-of-3",
                                               f"{LOCK_NAME}.shard-2-of-3"]
    finally:
        for fd in held:
            os.close(fd)
    assert shards_in_use(tmp_path, 2) == [] and shards_in_use(tmp_path / "missing", 2) == []


# ------------------------------------------------------------------------- the pieces

def test_the_registry_is_private(tmp_path, monkeypatch):
    run = tmp_path / "run"
    assert locks._registry() == run / "npr-locks"
    assert (run / "npr-locks").stat().st_mode & 0o777 == 0o700
    monkeypatch.setattr(locks.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    os.chmod(run / "npr-locks", 0o777)                            # writable by others: not used
    assert locks._registry() == tmp_path / "tmp" / f"npr-locks-{os.getuid()}"
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    assert locks._registry() == tmp_path / "tmp" / f"npr-locks-{os.getuid()}"
    (tmp_path / "tmp" / f"npr-locks-{os.getuid()}").rmdir()
    (tmp_path / "tmp" / f"npr-locks-{os.getuid()}").write_text("")  # not a folder
    assert locks._registry() is None
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "none" / "deeper"))   # cannot be made
    assert locks._registry() is None


def test_the_registry_falls_back_past_a_runtime_folder_it_cannot_make(tmp_path, monkeypatch):
    """An XDG_RUNTIME_DIR where no folder can be made: the temporary folder's; one that
    others may pass through but not write to is still private."""
    monkeypatch.setattr(locks.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "none" / "deeper"))
    fallback = tmp_path / "tmp" / f"npr-locks-{os.getuid()}"
    assert locks._registry() == fallback
    os.chmod(fallback, 0o711)
    assert locks._registry() == fallback


def test_entering_a_held_lock_keeps_it(tmp_path):
    lock = FolderLock(tmp_path / "o").acquire()
    fd = lock.fd
    with lock as same:
        assert same is lock and lock.fd == fd
    assert lock.fd is None


def test_holder_text(tmp_path):
    p = tmp_path / LOCK_NAME
    for note, text in (({"pid": 7, "host": "h"}, "pid 7 on h"),
                       ({"pid": 7, "host": "h", "purpose": "npr batch"}, "pid 7 on h (npr batch)"),
                       ({"pid": 7, "host": "h", "purpose": "npr batch", "since": "then"},
                        "pid 7 on h (npr batch, since then)"),
                       ({"pid": 7, "host": "h", "since": "then"}, "pid 7 on h"),
                       ({"host": "h"}, "another process"), ([1, 2], "another process")):
        p.write_text(json.dumps(note))
        assert locks._holder(p) == text, note
    for raw in (b"[1, 2]", b"7", b'"pid"'):                         # JSON, but not a note
        p.write_bytes(raw)
        assert locks._lock_info(p) == {}
    for raw in (b"not json", b"\xff\xfe", b""):
        p.write_bytes(raw)
        assert locks._lock_info(p) == {} and locks._holder(p) == "another process"
    p.write_text(json.dumps({"pid": 1, "host": "h", "pad": "x" * (1 << 16)}))   # too long to be a note
    assert locks._lock_info(p) == {}
    p.unlink()
    os.symlink(tmp_path / "elsewhere", p)
    (tmp_path / "elsewhere").write_text(json.dumps({"pid": 1, "host": "h"}))
    assert locks._lock_info(p) == {}                                 # never through a link
    assert locks._lock_info(tmp_path / "missing") == {}


def test_pid_alive_asks_without_signalling(monkeypatch):
    assert locks._pid_alive(os.getpid())
    assert not locks._pid_alive(_dead_pid())
    # a live process that a signal would end is left running
    child = subprocess.Popen([sys.executable, "-c", "import signal, time\n"
                              "for s in (signal.SIGHUP, signal.SIGINT, signal.SIGTERM):\n"
                              "    signal.signal(s, signal.SIG_DFL)\n"
                              "print('ready', flush=True)\ntime.sleep(30)"], stdout=subprocess.PIPE)
    try:
        assert child.stdout.readline() == b"ready\n"
        assert locks._pid_alive(child.pid)
        time.sleep(0.2)
        assert child.poll() is None
    finally:
        child.kill()
        child.wait()

    def not_ours(pid, sig):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(locks.os, "kill", not_ours)
    assert locks._pid_alive(12345)                              # another user's process: alive


def test_open_plain_opens_regular_files_only(tmp_path):
    (tmp_path / "f").write_text("x")
    fd = locks._open_plain(tmp_path / "f")
    assert fd is not None and os.read(fd, 1) == b"x"
    os.close(fd)
    os.symlink(tmp_path / "f", tmp_path / "link")
    os.mkfifo(tmp_path / "pipe")
    for p in ("link", "pipe", "missing", "."):
        assert locks._open_plain(tmp_path / p) is None, p


def test_held_sees_another_files_lock_and_lets_go(tmp_path):
    (tmp_path / "f").write_text("")
    mine = os.open(tmp_path / "f", os.O_RDONLY)
    assert not locks._held(mine)
    other = _hold(tmp_path / "f")                               # the probe let go: this one gets it
    assert locks._held(mine)
    os.close(other)
    os.close(mine)


def test_tree_holder(tmp_path):
    assert locks._tree_holder(tmp_path) is None                 # no lock file
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 3, "host": "h", "tree": True}))
    assert locks._tree_holder(tmp_path) is None                 # not held
    fd = _hold(tmp_path / LOCK_NAME)
    try:
        assert locks._tree_holder(tmp_path) == "pid 3 on h"
        (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 3, "host": "h"}))
        assert locks._tree_holder(tmp_path) == "pid 3 on h"     # an older note: a tree
        (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 3, "host": "h", "tree": False}))
        assert locks._tree_holder(tmp_path) is None
    finally:
        os.close(fd)


# ------------------------------------------------------------------------- without flock

def test_without_flock_an_exclusive_lock_is_a_pid_file(tmp_path, no_flock, monkeypatch):
    from nprcli.fileio import FILE_MODE

    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    lock = FolderLock(tmp_path, purpose="npr render").acquire()
    assert (tmp_path / LOCK_NAME).stat().st_mode & 0o777 == FILE_MODE
    assert _note(tmp_path)["pid"] == os.getpid() and _note(tmp_path)["purpose"] == "npr render"
    t0 = time.monotonic()
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path, wait=0.2).acquire()                # its process lives: busy
    assert time.monotonic() - t0 >= 0.2
    assert e.value.what.startswith(f"output folder {tmp_path} is in use by pid {os.getpid()}")
    lock.release()
    assert not (tmp_path / LOCK_NAME).exists()
    assert os.listdir(tmp_path / "cwd") == []                   # nothing written elsewhere


def test_without_flock_a_dead_processs_pid_file_is_stale(tmp_path, no_flock):
    host = socket.gethostname()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": _dead_pid(), "host": host}))
    with FolderLock(tmp_path, purpose="mine"):
        assert _note(tmp_path)["purpose"] == "mine"
    for note in ({"pid": _dead_pid(), "host": "elsewhere"},     # another host's: cannot tell
                 {"pid": "x", "host": host}, {"host": host}):
        (tmp_path / LOCK_NAME).write_text(json.dumps(note))
        with pytest.raises(OutputError):
            FolderLock(tmp_path).acquire()


def test_without_flock_a_pid_file_freed_while_waiting_is_taken(tmp_path, no_flock):
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))
    threading.Timer(0.2, os.unlink, [tmp_path / LOCK_NAME]).start()
    t0 = time.monotonic()
    with FolderLock(tmp_path, wait=5.0, purpose="second"):
        assert time.monotonic() - t0 < 0.9                      # retried often, not once a second
        assert _note(tmp_path)["purpose"] == "second"


def test_without_flock_a_pid_file_that_cannot_be_made_names_it(tmp_path, no_flock, monkeypatch):
    real_open = os.open

    def full(path, flags, *mode):
        if flags & os.O_EXCL and not flags & getattr(os, "O_CLOEXEC", 0):    # the pid file's create
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_open(path, flags, *mode)
    monkeypatch.setattr(locks.os, "open", full)
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path).acquire()
    assert e.value.what.startswith(f"cannot create the lock file {tmp_path / LOCK_NAME} (")
    assert "space" in e.value.what


def test_without_flock_nothing_is_held(tmp_path, no_flock):
    (tmp_path / "f").write_text("")
    fd = os.open(tmp_path / "f", os.O_RDONLY)
    try:
        assert not locks._held(fd)                              # no flock: no holder to see
    finally:
        os.close(fd)


def test_without_flock_shards_hold_no_pid_file(tmp_path, no_flock):
    with FolderLock(tmp_path, shared=True) as a, FolderLock(tmp_path, shared=True):
        assert a.fd is None
        assert not (tmp_path / LOCK_NAME).exists()


def test_another_flock_failure_is_an_output_error(tmp_path, monkeypatch):
    def flock(fd, op):
        raise OSError(errno.EIO, "Input/output error")
    monkeypatch.setattr(locks.fcntl, "flock", flock)
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path).acquire()
    assert e.value.what.startswith(f"cannot lock {tmp_path / LOCK_NAME}")


# ------------------------------------------------------------------------- registry entries

def _entry(root):
    import hashlib

    return hashlib.sha256(str(root.resolve()).encode()).hexdigest()[:32]


def test_a_registry_entry_is_private_and_never_a_link(tmp_path):
    reg = locks._registry()
    root = tmp_path / "root"
    with FolderLock(root, tree=True):
        assert (reg / _entry(root)).stat().st_mode & 0o777 == 0o600
    (tmp_path / "target").write_text("keep")
    os.symlink(tmp_path / "target", reg / _entry(root))          # planted where the entry goes
    with FolderLock(root, tree=True):
        pass
    assert (tmp_path / "target").read_text() == "keep"


def test_a_registry_entry_being_looked_at_is_waited_for(tmp_path):
    """Another run holds the entry while it checks whether it is stale: registering waits
    for it (briefly, retrying often) instead of going without."""
    reg = locks._registry()
    root = tmp_path / "root"
    fd = _hold(reg / _entry(root))
    threading.Timer(0.2, os.close, [fd]).start()
    t0 = time.monotonic()
    with FolderLock(root, tree=True):
        assert time.monotonic() - t0 < 0.8
        assert registered_trees(reg) == [root.resolve()]


def test_a_registry_entry_held_too_long_is_gone_without(tmp_path):
    """After a second the tree goes unregistered; its lock file still keeps runs out of it."""
    reg = locks._registry()
    root = tmp_path / "root"
    fd = _hold(reg / _entry(root))
    try:
        t0 = time.monotonic()
        with FolderLock(root, tree=True) as lock:
            assert 0.9 <= time.monotonic() - t0 < 1.8
            assert lock._entry is None
            with pytest.raises(OutputError):
                FolderLock(root / "x").acquire()
    finally:
        os.close(fd)


def test_a_registry_without_flock_leaves_the_tree_unregistered(tmp_path, monkeypatch):
    real = fcntl.flock

    def flock(fd, op):
        if op == fcntl.LOCK_SH | fcntl.LOCK_NB:                 # the registry's shared hold fails
            raise OSError(errno.ENOLCK, "No locks available")
        return real(fd, op)
    monkeypatch.setattr(locks.fcntl, "flock", flock)
    with FolderLock(tmp_path / "root", tree=True) as lock:
        assert lock._entry is None and lock.fd is not None


def test_a_lock_file_removed_between_its_open_and_its_check_is_opened_again(tmp_path, monkeypatch):
    # a holder releasing the lock unlinks its file: a writer that had just opened it sees
    # a regular file with no links -- removed meanwhile, not a planted hard link
    import os as _os

    from nprcli import fileio

    target = tmp_path / ".npr-lock"
    target.write_bytes(b"")
    real = _os.fstat
    calls = []

    def racing(fd):
        st = real(fd)
        if not calls:
            calls.append(fd)
            _os.unlink(target)          # the release lands here
            return real(fd)
        return st

    monkeypatch.setattr(fileio.os, "fstat", racing)
    fd = fileio.open_own_file(target, "lock file")
    try:
        assert calls and target.exists() and _os.fstat(fd).st_nlink == 1
    finally:
        _os.close(fd)
