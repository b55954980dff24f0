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
