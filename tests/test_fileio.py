"""Atomic writes."""

import pytest

from sfdqn.fileio import atomic_write


def test_writes_and_replaces(tmp_path):
    path = tmp_path / "sub" / "f.txt"
    atomic_write(path, lambda h: h.write("one"), text=True)
    atomic_write(path, lambda h: h.write(b"two"))
    assert path.read_bytes() == b"two"
    assert oct(path.stat().st_mode & 0o777) == "0o644"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")

    def boom(handle):
        handle.write(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(path, boom)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_a_full_disk_is_said_as_such(tmp_path, monkeypatch):
    import errno
    import shutil
    from collections import namedtuple

    from sfdqn import fileio

    def enospc(handle):
        raise OSError(errno.ENOSPC, "No space left on device")

    target = tmp_path / "x.bin"
    with pytest.raises(OSError, match=r"No space left on device while writing .*x\.bin") as info:
        fileio.atomic_write(target, enospc)
    assert info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []  # no temporary file left

    def torch_like(handle):  # what torch.save says when the disk fills
        handle.write(b"\0" * 1000)
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 64")

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda _: usage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(OSError, match="No space left on device") as info:
        fileio.atomic_write(target, torch_like)
    assert isinstance(info.value.__cause__, RuntimeError)
    monkeypatch.setattr(shutil, "disk_usage", lambda _: usage(10**9, 0, 10**9))
    with pytest.raises(RuntimeError, match="unexpected pos"):  # space left: the writer's error
        fileio.atomic_write(target, torch_like)
