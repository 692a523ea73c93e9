"""``uvms.atomic``: a file is replaced in one step, or not at all; no temporary file is left behind."""

from __future__ import annotations

import os
import stat

import pytest

from uvms import atomic
from uvms.atomic import write_bytes_atomic, write_text_atomic


def test_writes_new_and_replaces_existing_files(tmp_path):
    path = tmp_path / "row.json"
    assert write_text_atomic(path, "first ü\n") == path
    assert path.read_text(encoding="utf-8") == "first ü\n"
    write_bytes_atomic(path, b"\x00second")
    assert path.read_bytes() == b"\x00second"
    assert [p.name for p in tmp_path.iterdir()] == ["row.json"]


def test_permissions_follow_the_umask_like_open(tmp_path):
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644  # not mkstemp's 0o600


@pytest.mark.parametrize("exc", [OSError("disk full"), KeyboardInterrupt()], ids=["error", "ctrl-c"])
def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch, exc):
    path = tmp_path / "summary.json"
    path.write_text("old")

    def fail(fd):
        raise exc

    monkeypatch.setattr(atomic.os, "fsync", fail)  # after the data were written, before the rename
    with pytest.raises(type(exc)):
        write_text_atomic(path, "new, but never complete")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_a_missing_folder_is_an_error_and_creates_nothing(tmp_path):
    with pytest.raises(FileNotFoundError):
        write_text_atomic(tmp_path / "no" / "such.json", "x")
    assert not list(tmp_path.iterdir())
