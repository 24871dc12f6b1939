"""`sma-cosim figures`: the table covers exactly docs/*.png, every command in it is one the
CLI accepts, bad names are refused before any work, and a figure is regenerated into --out
as a whole PNG without touching the working directory or the repository."""

import importlib.util
import subprocess
from pathlib import Path

import pytest

from harness.cli import figures
from harness.cli.figures import FIGURES, PNG_SIGNATURE, SMA_COSIM, Figure
from harness.cli.main import main, make_parser

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _git_status() -> str:
    return subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout


def test_the_table_names_exactly_the_pictures_in_docs():
    assert sorted(FIGURES) == sorted(p.stem for p in DOCS.glob("*.png"))
    assert all(name == figure.name for name, figure in FIGURES.items())


@pytest.mark.parametrize("name", list(FIGURES))
def test_every_figure_command_is_one_the_cli_accepts(name):
    figure = FIGURES[name]
    assert not Path(figure.made).is_absolute()  # made inside the working directory
    if figure.command[0] == SMA_COSIM:
        args = make_parser().parse_args(list(figure.command[1:]))
        assert callable(args.func)
    else:  # `python3 -m module ...`: a module with a command-line entry point
        assert figure.command[:2] == ("python3", "-m")
        spec = importlib.util.find_spec(figure.command[2])
        assert spec is not None and spec.origin is not None
        assert 'if __name__ == "__main__":' in Path(spec.origin).read_text()


def test_unknown_only_names_are_refused_before_any_work(tmp_path, monkeypatch, capsys):
    def no_work(*args, **kwargs):
        raise AssertionError("work started")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(figures, "regenerate", no_work)
    code = main(["figures", "--only", "strain_pi_ki55", "nonsense", "--out", "figs"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "nonsense" in err[0] and "strain_pi_ki55" not in err[0]
    assert list(tmp_path.iterdir()) == []


def test_list_prints_every_figure_with_its_command(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["figures", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(FIGURES)
    for line, figure in zip(lines, FIGURES.values(), strict=True):
        assert figure.line() in line
    assert list(tmp_path.iterdir()) == []


def test_a_figure_is_regenerated_as_a_png_and_a_failing_one_keeps_its_old_picture(
    tmp_path, monkeypatch, capsys
):
    broken = Figure("broken", (SMA_COSIM, "run", "no_such_loop", "--plot", "b.png"), "b.png")
    monkeypatch.setitem(FIGURES, broken.name, broken)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "figs"
    out.mkdir()
    (out / "strain_pi_ki55.png").write_bytes(b"stale")
    (out / "broken.png").write_bytes(b"old picture")
    before = _git_status()
    code = main(["figures", "--only", "strain_pi_ki55", "broken", "--out", "figs"])
    captured = capsys.readouterr()
    assert code == 1
    assert "broken" in captured.err and "strain_pi_ki55" not in captured.err
    png = (out / "strain_pi_ki55.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 10_000
    assert (out / "broken.png").read_bytes() == b"old picture"
    assert sorted(p.name for p in tmp_path.rglob("*")) == [
        "broken.png",
        "figs",
        "strain_pi_ki55.png",
    ]
    assert _git_status() == before
