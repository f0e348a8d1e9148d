"""terrain_model.atomic: the one way every writer puts a file (or a folder of files) in place."""

from __future__ import annotations

import os

import pytest

from rtc_terrain.terrain_model import atomic
from rtc_terrain.terrain_model.errors import HeightmapError, OutputError


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_write_bytes_refuses_then_replaces(tmp_path):
    p = tmp_path / "a.bin"
    atomic.write_bytes(p, b"one")
    with pytest.raises(OutputError) as ei:
        atomic.write_bytes(p, b"two")
    assert str(p) in str(ei.value) and "already exists" in str(ei.value)
    assert "overwrite=True" in str(ei.value) and p.read_bytes() == b"one"
    atomic.write_text(p, "zwei ✓", overwrite=True)
    assert p.read_text(encoding="utf-8") == "zwei ✓" and listing(tmp_path) == ["a.bin"]


def test_callers_error_type_and_wording(tmp_path):
    p = tmp_path / "m.r8"
    p.write_bytes(b"x")
    with pytest.raises(HeightmapError) as ei:
        atomic.write_bytes(p, b"y", error=HeightmapError, overwrite_fix="tick Overwrite")
    assert ei.value.path == str(p) and ei.value.fix == "tick Overwrite"
    with pytest.raises(OutputError, match="does not exist"):
        atomic.write_bytes(tmp_path / "no" / "x.bin", b"y")
    with pytest.raises(OutputError, match="is a directory"):
        atomic.write_bytes(tmp_path, b"y", overwrite=True)


def test_temporary_beside_target_with_suffix_exclusive_and_removed(tmp_path):
    target = tmp_path / "out.png"
    with atomic.atomic_output(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and atomic.TEMP_MARK in tmp.name
        assert tmp.name.startswith(".") and tmp.is_file() and tmp.stat().st_size == 0
        with pytest.raises(FileExistsError):                       # created with O_EXCL
            os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
        tmp.write_bytes(b"abc")
        assert not target.exists()
    assert target.read_bytes() == b"abc" and listing(tmp_path) == ["out.png"]


def test_own_temps_finds_this_process_temporaries_only(tmp_path):
    target = tmp_path / "frame [1].png"                 # glob characters in the name
    other = tmp_path / f".frame [1].{os.getpid() + 1}-0123456789ab{atomic.TEMP_MARK}.png"
    other.write_bytes(b"another process's render")
    (tmp_path / f".frame [1]x.{os.getpid()}-0123456789ab{atomic.TEMP_MARK}.png").write_bytes(b"")
    assert atomic.own_temps(target) == []
    with atomic.atomic_output(target) as tmp:
        assert atomic.own_temps(target) == [tmp]
        tmp.write_bytes(b"abc")
    assert atomic.own_temps(target) == [] and other.exists()


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failure_or_interrupt_leaves_the_target(tmp_path, exc):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(type(exc)):
        with atomic.atomic_output(target, overwrite=True) as tmp:
            tmp.write_bytes(b"half")
            raise exc
    assert target.read_bytes() == b"old" and listing(tmp_path) == ["out.bin"]


def test_empty_result_is_a_failed_write(tmp_path):
    with pytest.raises(OutputError, match="produced no data"):
        with atomic.atomic_output(tmp_path / "x.bin"):
            pass
    assert listing(tmp_path) == []


def test_oserror_names_the_target_and_cleans_up(tmp_path, monkeypatch):
    def full(*a):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(OutputError) as ei:
        atomic.write_bytes(tmp_path / "x.bin", b"data")
    assert "No space left" in str(ei.value) and str(tmp_path / "x.bin") in str(ei.value)
    assert listing(tmp_path) == []


def test_created_meanwhile_is_not_overwritten(tmp_path):
    target = tmp_path / "x.bin"
    with pytest.raises(OutputError, match="created while writing"):
        with atomic.atomic_output(target) as tmp:
            tmp.write_bytes(b"mine")
            target.write_bytes(b"theirs")
    assert target.read_bytes() == b"theirs" and listing(tmp_path) == ["x.bin"]


def test_fsync_before_rename(tmp_path, monkeypatch):
    order = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(atomic.os, "fsync", lambda fd: (order.append("fsync"), real_fsync(fd)))
    monkeypatch.setattr(atomic.os, "replace",
                        lambda a, b: (order.append("replace"), real_replace(a, b)))
    atomic.write_bytes(tmp_path / "x.bin", b"data")
    assert order == ["fsync", "replace"]


def test_folder_appears_whole(tmp_path):
    out = tmp_path / "export"
    with atomic.atomic_folder(out) as tmp:
        (tmp / "a.h").write_text("a")
        (tmp / "b.rib").write_text("b")
        assert not out.exists()
    assert listing(out) == ["a.h", "b.rib"] and listing(tmp_path) == ["export"]


def test_folder_into_existing_replaces_only_its_files(tmp_path):
    out = tmp_path / "export"
    out.mkdir()
    (out / "a.h").write_text("old")
    (out / "keep.txt").write_text("mine")
    with pytest.raises(OutputError, match="not empty"):
        with atomic.atomic_folder(out) as tmp:
            pass
    with atomic.atomic_folder(out, overwrite=True) as tmp:
        (tmp / "a.h").write_text("new")
    assert (out / "a.h").read_text() == "new" and (out / "keep.txt").read_text() == "mine"
    assert listing(out) == ["a.h", "keep.txt"]


def test_folder_failure_leaves_nothing(tmp_path):
    out = tmp_path / "export"
    with pytest.raises(ValueError):
        with atomic.atomic_folder(out) as tmp:
            (tmp / "a.h").write_text("a")
            raise ValueError("writer bug")
    assert listing(tmp_path) == []
