"""The output-folder lock (nprcli.locks, docs/security.md) against files that change under
it: a link planted at the lock file's name between two of its opens."""

from __future__ import annotations

import os

import pytest

from nprcli import locks
from nprcli.errors import OutputError
from nprcli.locks import LOCK_NAME, FolderLock


@pytest.fixture(autouse=True)
def _own_registry(tmp_path, monkeypatch):
    """Each test its own registry of trees in use."""
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "run"))
    (tmp_path / "run").mkdir(mode=0o700)


def test_without_flock_a_link_planted_at_the_pid_file_is_refused_by_name(tmp_path, no_flock, monkeypatch):
    """The pid file's create finds a link another user planted after the lock file's first
    open: the run is refused naming the lock file and the link, and the file the link points
    to is neither followed nor written."""
    target = tmp_path / "target"
    target.write_text("keep")
    path = tmp_path / LOCK_NAME
    real_open = os.open

    def planting(p, flags, *mode):
        if flags & os.O_EXCL and not flags & getattr(os, "O_CLOEXEC", 0) and not os.path.lexists(path):
            os.symlink(target, path)                # lands between acquire's open and the create
        return real_open(p, flags, *mode)
    monkeypatch.setattr(locks.os, "open", planting)
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path).acquire()
    assert e.value.what == f"lock file {path} is a symbolic link, not a file npr made"
    assert target.read_text() == "keep" and os.path.islink(path)


def _entry(root):
    import hashlib

    return hashlib.sha256(str(root.resolve()).encode()).hexdigest()[:32]


@pytest.mark.parametrize("replaced", [False, True])
def test_a_registry_entry_removed_between_its_open_and_its_check_is_opened_again(tmp_path, monkeypatch, replaced):
    """Another run removes the entry as stale (and a third may make it afresh) between this
    run's open and its look at the name: the file this run opened is no longer the entry,
    so it opens the name again and registers there, where later runs look."""
    reg = locks._registry()
    root = tmp_path / "root"
    root.mkdir()
    entry = reg / _entry(root)
    real_lstat = os.lstat
    raced = []

    def racing(p, *a, **k):
        if os.fspath(p) == os.fspath(entry) and not raced:
            raced.append(p)
            os.unlink(entry)
            if replaced:
                entry.write_bytes(b"")
        return real_lstat(p, *a, **k)
    monkeypatch.setattr(locks.os, "lstat", racing)
    with FolderLock(root, tree=True) as lock:
        assert raced and lock._entry is not None and lock._entry[1] == entry
        assert locks.registered_trees(reg) == [root.resolve()]
        with pytest.raises(OutputError):
            FolderLock(root / "x").acquire()
        monkeypatch.setattr(locks.os, "lstat", real_lstat)
    assert os.listdir(reg) == []


def test_a_folder_inside_a_tree_whose_lock_file_was_removed_is_still_refused(tmp_path):
    """Someone removes a running tree's ``.npr-lock`` by hand: the folders inside it are no
    longer seen through the lock file, but the registry still names the tree."""
    root = (tmp_path / "root").resolve()
    inner = root / "x"
    with FolderLock(root, purpose="npr batch", tree=True):
        os.unlink(root / LOCK_NAME)
        with pytest.raises(OutputError) as e:
            FolderLock(inner).acquire()
        assert e.value.what == f"output folder {inner} lies inside {root}, which another process is writing"
        assert e.value.where == str(root / LOCK_NAME)
        assert not (inner / LOCK_NAME).exists()


def test_a_lock_already_acquired_is_entered_without_locking_again(tmp_path):
    lock = FolderLock(tmp_path).acquire()
    fd = lock.fd
    with lock as entered:                       # not a second flock of its own folder
        assert entered is lock and lock.fd == fd
    assert lock.fd is None and not (tmp_path / LOCK_NAME).exists()


def test_the_registry_falls_back_to_the_temporary_folder_and_takes_a_folder_only_others_can_read(
        tmp_path, monkeypatch):
    monkeypatch.setattr(locks.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    run = tmp_path / "run" / "npr-locks"
    assert locks._registry() == run
    os.chmod(run, 0o755)                        # readable and searchable by others, writable by no one else
    assert locks._registry() == run
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "none" / "deeper"))   # cannot be made: the next
    assert locks._registry() == tmp_path / "tmp" / f"npr-locks-{os.getuid()}"


def _hold(path):
    """An open file holding a flock on ``path`` (as another run would)."""
    import fcntl

    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def test_registered_trees_skips_only_the_entry_named_and_reads_any_bytes(tmp_path):
    """The run's own entry is passed over, not the ones after it, and so is a name that is
    no regular file; an entry that is not UTF-8 (another program's, or damaged) is read with
    replacement characters, not an error."""
    reg = tmp_path / "reg"
    reg.mkdir()
    (reg / "0").mkdir()                         # sorted first: not an entry, the rest still read
    held = [_hold(reg / name) for name in ("a", "b", "c")]
    os.pwrite(held[0], b"/a", 0)
    os.pwrite(held[1], b"/b", 0)
    os.pwrite(held[2], b"/c\xff", 0)
    try:
        assert locks.registered_trees(reg, skip="a") == [locks.Path("/b"), locks.Path("/c\ufffd")]
        assert locks.registered_trees(reg, skip="b") == [locks.Path("/a"), locks.Path("/c\ufffd")]
    finally:
        for fd in held:
            os.close(fd)


def test_a_lock_file_removed_as_it_is_locked_is_made_afresh(tmp_path, monkeypatch):
    """The holder lets go and removes the file just as this run's flock lands on it: this
    run locks the file now at the name, so a third run is refused, not given another file."""
    real = locks.fcntl.flock
    removed = []

    def flock(fd, op):
        real(fd, op)
        if not removed and op & locks.fcntl.LOCK_EX:
            removed.append(fd)
            os.unlink(tmp_path / LOCK_NAME)
    monkeypatch.setattr(locks.fcntl, "flock", flock)
    with FolderLock(tmp_path) as lock:
        assert removed and lock._same(lock.fd)
        monkeypatch.setattr(locks.fcntl, "flock", real)
        with pytest.raises(OutputError):
            FolderLock(tmp_path).acquire()


def test_the_default_purpose_is_npr(tmp_path):
    import json

    with FolderLock(tmp_path):
        assert json.loads((tmp_path / LOCK_NAME).read_text())["purpose"] == "npr"


def test_refusals_name_the_folder_and_the_lock_file(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path / "file" / "out").acquire()
    assert e.value.what.startswith(f"cannot create the output folder {tmp_path / 'file' / 'out'} (")
    (tmp_path / "target").write_text("keep")
    os.symlink(tmp_path / "target", tmp_path / LOCK_NAME)
    with pytest.raises(OutputError) as e:
        FolderLock(tmp_path).acquire()
    assert e.value.what == f"lock file {tmp_path / LOCK_NAME} is a symbolic link, not a file npr made"
    assert (tmp_path / "target").read_text() == "keep"


def test_a_busy_lock_is_retried_often(tmp_path):
    import threading
    import time

    first = FolderLock(tmp_path).acquire()
    threading.Timer(0.2, first.release).start()
    t0 = time.monotonic()
    with FolderLock(tmp_path, wait=5.0):
        assert time.monotonic() - t0 < 0.9                      # not once a second


def test_a_busy_lock_is_refused_at_once_by_default(tmp_path):
    import time

    with FolderLock(tmp_path):
        t0 = time.monotonic()
        with pytest.raises(OutputError):
            FolderLock(tmp_path).acquire()
        assert time.monotonic() - t0 < 0.5                      # no wait unless asked for
