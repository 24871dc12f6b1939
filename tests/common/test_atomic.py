"""harness.common.atomic: a file is its old whole self or its new whole self, never a mix; a data
file and its sidecar are never taken as a pair unless written together (issue 16, item 3)."""

import errno
import json
import os

import pytest

from harness.common import atomic


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_a_writer_that_fails_halfway_leaves_the_old_file_whole(tmp_path):
    target = tmp_path / "data.csv"
    target.write_text("old, whole\n")
    with pytest.raises(RuntimeError), atomic.replacing(target) as tmp:
        tmp.write_text("new, but half")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "old, whole\n"
    assert _leftovers(tmp_path) == []


def test_the_temporary_file_is_hidden_from_a_glob_of_the_targets_kind(tmp_path):
    with atomic.replacing(tmp_path / "point.json") as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".") and tmp.suffix == ".tmp"
        tmp.write_text("{}")
        assert list(tmp_path.glob("*.json")) == []
    assert [p.name for p in tmp_path.glob("*.json")] == ["point.json"]


def test_a_figure_is_written_in_the_format_of_its_suffix(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for name, magic in (("f.png", b"\x89PNG"), ("f.svg", b"<?xml"), ("f.pdf", b"%PDF")):
        fig, _ = plt.subplots()
        atomic.save_figure(fig, tmp_path / name)
        assert (tmp_path / name).read_bytes().startswith(magic)


def test_a_full_disk_is_reported_naming_the_file(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", full)
    target = tmp_path / "run.csv"
    with pytest.raises(atomic.WriteError, match=r"cannot write .*run\.csv: \[Errno 28\]"):
        atomic.write_text(target, "x")
    assert not target.exists() and _leftovers(tmp_path) == []


def test_a_folder_in_the_way_is_refused_naming_it(tmp_path):
    (tmp_path / "run.json").mkdir()
    with pytest.raises(atomic.WriteError, match=r"run\.json: it is a folder"):
        atomic.write_pair(tmp_path / "run.csv", tmp_path / "run.json", lambda p: None, {})
    assert not (tmp_path / "run.csv").exists()


def test_a_pair_carries_the_data_digest_and_a_mixed_pair_is_refused(tmp_path):
    data, meta = tmp_path / "run.csv", tmp_path / "run.json"
    atomic.write_pair(data, meta, lambda p: p.write_text("t\n1\n"), {"run": 1})
    info = json.loads(meta.read_text())
    atomic.check_pair(data, info, meta)
    data.write_text("t\n")  # e.g. a killed rerun's truncated CSV beside the old JSON
    with pytest.raises(atomic.PairError, match=r"do not match run\.json"):
        atomic.check_pair(data, info, meta)


def test_a_failed_rewrite_of_a_pair_leaves_the_old_pair(tmp_path):
    data, meta = tmp_path / "run.csv", tmp_path / "run.json"
    atomic.write_pair(data, meta, lambda p: p.write_text("old\n"), {"v": "old"})

    def fails(path):
        path.write_text("new, half")
        raise KeyboardInterrupt  # SIGTERM arrives as this in the CLI

    with pytest.raises(KeyboardInterrupt):
        atomic.write_pair(data, meta, fails, {"v": "new"})
    assert data.read_text() == "old\n" and json.loads(meta.read_text())["v"] == "old"
    assert _leftovers(tmp_path) == []


def test_the_data_and_its_sidecar_cannot_be_one_file(tmp_path):
    with pytest.raises(atomic.WriteError, match="would be one file"):
        atomic.write_pair(tmp_path / "x.json", tmp_path / "x.json", lambda p: None, {})
