"""Issue 16, items 1-3: no command loses a good result file, writes a partial one, or finds
a bad output path only after the run."""

import json
import os
import signal

import pandas as pd
import pytest

from harness.cli.main import main
from harness.master import algorithm as master
from harness.master.results import read_csv


def _run(ssp_dir, *extra):
    return main(["run", str(ssp_dir / "strain_pi_ki55.ssp"), "--stop", "1", *extra])


def _no_run(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(master, "run", refuse)


def test_out_naming_a_json_is_refused_so_the_sidecar_never_overwrites_the_results(
    ssp_dir, tmp_path, capsys, monkeypatch
):
    _no_run(monkeypatch)
    assert _run(ssp_dir, "--out", str(tmp_path / "x.json")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must end in .csv" in err[0]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "culprit"),
    [
        (["--out", "{t}/r.csv", "--plot", "{t}/r.bmp"], "unknown figure format '.bmp'"),
        (["--out", "{t}/r.csv", "--plot", "{t}/folder"], "unknown figure format"),
        (["--out", "{t}/r.csv", "--plot", "{t}/file.txt/p.png"], "is not a folder"),
        (["--out", "{t}/sidecar.csv"], "sidecar.json is a folder"),
        (["--out", "{t}/folder.csv"], "folder.csv is a folder"),
    ],
)
def test_a_bad_output_path_fails_before_the_run_leaving_nothing(
    ssp_dir, tmp_path, capsys, monkeypatch, args, culprit
):
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder.csv").mkdir()
    (tmp_path / "sidecar.json").mkdir()
    (tmp_path / "file.txt").write_text("a file")
    before = sorted(tmp_path.iterdir())
    _no_run(monkeypatch)
    assert _run(ssp_dir, *[a.format(t=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and culprit in err[0]
    assert sorted(tmp_path.iterdir()) == before


def test_the_results_pair_carries_the_csv_digest_and_reads_back(ssp_dir, tmp_path):
    out = tmp_path / "run.csv"
    assert _run(ssp_dir, "--out", str(out)) == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    assert len(meta["data_sha256"]) == 64
    frame = read_csv(out)
    assert frame.attrs["system"] == meta["system"] and len(frame) == 101


def test_sigterm_during_the_csv_write_leaves_the_previous_pair_whole(
    ssp_dir, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "run.csv"
    assert _run(ssp_dir, "--out", str(out)) == 0
    good = out.read_bytes(), out.with_suffix(".json").read_bytes()
    to_csv = pd.DataFrame.to_csv

    def killed_halfway(self, path, *args, **kwargs):
        to_csv(self.iloc[:10], path, *args, **kwargs)  # a partial file on disk ...
        os.kill(os.getpid(), signal.SIGTERM)  # ... when the signal arrives

    monkeypatch.setattr(pd.DataFrame, "to_csv", killed_halfway)
    assert _run(ssp_dir, "--out", str(out), "--set", "controller.Kp=100") == 130
    assert (out.read_bytes(), out.with_suffix(".json").read_bytes()) == good
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_killed_rerun_cannot_leave_a_csv_that_passes_for_the_old_json(ssp_dir, tmp_path):
    out = tmp_path / "run.csv"
    assert _run(ssp_dir, "--out", str(out)) == 0
    out.write_bytes(b"")  # what a SIGKILLed non-atomic writer left behind
    with pytest.raises(ValueError, match=r"do not match run\.json"):
        read_csv(out)


def _characterise(wire_fmu, out, *extra):
    return main(["characterise", "--fmu", str(wire_fmu), "--step", "20", "--out", str(out), *extra])


@pytest.mark.parametrize("peak", ["-5", "0", "nan", "1e12"])
def test_characterise_with_a_bad_peak_keeps_the_good_results(wire_fmu, tmp_path, capsys, peak):
    assert _characterise(wire_fmu, tmp_path) == 0
    files = sorted(tmp_path.iterdir())
    good = [f.read_bytes() for f in files]
    capsys.readouterr()
    assert _characterise(wire_fmu, tmp_path, "--peak-mA", peak) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--peak-mA" in err[0]
    assert sorted(tmp_path.iterdir()) == files
    assert [f.read_bytes() for f in files] == good


def test_characterise_whose_plot_fails_replaces_neither_file(wire_fmu, tmp_path, monkeypatch):
    from harness.analysis import characterisation

    assert _characterise(wire_fmu, tmp_path) == 0
    files = sorted(tmp_path.iterdir())
    good = [f.read_bytes() for f in files]

    def broken(*args):
        raise RuntimeError("the figure could not be drawn")

    monkeypatch.setattr(characterisation, "plot", broken)
    assert _characterise(wire_fmu, tmp_path, "--peak-mA", "300") == 1
    assert sorted(tmp_path.iterdir()) == files
    assert [f.read_bytes() for f in files] == good
