"""Sweeps: point expansion, one summary row per point, failed points recorded with the FMU's
message, the heat map, and the summary (scalars from the runs' own equations)."""

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.master.algorithm import run
from harness.sweeps import SweepError, grid_points, parse_grid, run_sweep, sample_points
from harness.sweeps.scalars import summary_row

LOOP = "strain_pi_ki55"
STOP = 4.0  # s: a short run keeps each point near 0.3 s


@given(
    st.lists(
        st.lists(st.integers(-50, 50), min_size=1, max_size=4, unique=True),
        min_size=1,
        max_size=3,
    )
)
@settings(max_examples=40, deadline=None)
def test_a_grid_is_full_factorial_with_the_first_axis_slowest(axes):
    texts = [f"c{i}.v={','.join(map(str, values))}" for i, values in enumerate(axes)]
    points = grid_points(parse_grid(texts))
    combos = [tuple(p.values.values()) for p in points]
    assert combos == [tuple(map(float, c)) for c in itertools.product(*axes)]
    assert [p.index for p in points] == list(range(len(points)))


@pytest.mark.parametrize(
    ("texts", "message"),
    [
        (["Kp=1,2"], "must be named component.variable"),
        (["c.Kp"], "expected component.variable=v1,v2"),
        (["c.Kp=1,,2"], "empty value"),
        (["c.Kp=1,nan"], "is not finite"),
        (["c.Kp=1,1"], "repeated value"),
        (["c.Kp=1", "c.Kp=2"], "swept twice"),
        ([], "no --grid axis"),
    ],
)
def test_a_bad_grid_is_named_in_the_error(texts, message):
    with pytest.raises(SweepError, match=message):
        parse_grid(texts)


def test_a_sample_table_gives_one_point_per_row(tmp_path):
    table = tmp_path / "lhs.csv"
    table.write_text("controller.Kp,controller.Ki,wire.mass\n250.5,40,0.45\n310,61.25,0.5\n")
    points = sample_points(table)
    assert [p.values for p in points] == [
        {"controller.Kp": 250.5, "controller.Ki": 40.0, "wire.mass": 0.45},
        {"controller.Kp": 310.0, "controller.Ki": 61.25, "wire.mass": 0.5},
    ]
    assert points[1].sets() == ["controller.Kp=310.0", "controller.Ki=61.25", "wire.mass=0.5"]
    bad = tmp_path / "bad.csv"
    bad.write_text("Kp\n1\n")
    with pytest.raises(SweepError, match=r"bad\.csv: column: parameter 'Kp'"):
        sample_points(bad)


def test_summary_scalars_follow_from_the_run(loop_results):
    result = loop_results(LOOP)
    row = summary_row(result)
    current = result["wire.current"].to_numpy()
    voltage = result["wire.voltage"].to_numpy()
    energy = float(np.sum(voltage[1:] * current[1:] * 1e-3 * np.diff(result["time"])))
    assert row["max_current"] == pytest.approx(np.abs(current).max())
    assert row["energy"] == pytest.approx(energy * WIRE["n_parallel"])
    assert 0 < row["max_strain_error"] < 0.1  # % strain: every strain PI step settles
    assert row["steps"] == 4 and row["unsettled"] == 0


def test_a_grid_sweep_gives_one_row_per_point_and_a_failed_point_keeps_its_message(
    ssp_dir, tmp_path
):
    """3 x 3 grid; the negative wire length fails at initialisation, the rest finish."""
    points = grid_points(
        parse_grid([f"wire.length={WIRE['length']},-1,150", "controller.Ki=30,55,80"])
    )
    summary = run_sweep(
        ssp_dir / f"{LOOP}.ssp", points, tmp_path, workers=0, stop=STOP, progress=False, csv=True
    )
    assert len(summary) == 9 and list(summary["point"]) == list(range(9))
    failed = summary[summary["wire.length"] == -1]
    assert (failed["status"] == "failed").all()
    assert failed["error"].str.contains("parameter length = -1.0 mm: outside the allowed").all()
    good = summary[summary["wire.length"] != -1]
    assert (good["status"] == "ok").all() and good["max_current"].notna().all()
    assert len(pd.read_parquet(tmp_path / "summary.parquet")) == 9
    assert len(pd.read_csv(tmp_path / "summary.csv")) == 9
    # a longer wire needs the same current for the same strain: equal strain command,
    # so the point values really reached the plant (the voltage scales with the length)
    by = good.set_index(["wire.length", "controller.Ki"])
    assert by.loc[(150.0, 55.0), "energy"] > by.loc[(WIRE["length"], 55.0), "energy"]


def test_the_heat_map_and_line_plot_are_written(ssp_dir, tmp_path):
    from harness.sweeps import plot_summary

    points = grid_points(parse_grid(["controller.Kp=250,350", "controller.Ki=40,70"]))
    summary = run_sweep(
        ssp_dir / f"{LOOP}.ssp", points, tmp_path, workers=0, stop=STOP, progress=False
    )
    heat = plot_summary(
        summary, ["controller.Kp", "controller.Ki"], "max_current", tmp_path / "h.png"
    )
    line = plot_summary(summary.iloc[:2], ["controller.Ki"], "energy", tmp_path / "l.png")
    assert heat.stat().st_size > 10_000 and line.stat().st_size > 10_000
    with pytest.raises(SweepError, match="not a summary column"):
        plot_summary(summary, ["controller.Kp"], "nonsense", tmp_path / "x.png")


def test_a_rerun_reuses_finished_points_and_reruns_changed_ones(ssp_dir, tmp_path):
    ssp = ssp_dir / f"{LOOP}.ssp"
    points = grid_points(parse_grid(["controller.Ki=40,70"]))
    logged = []
    first = run_sweep(
        ssp, points, tmp_path, workers=0, stop=STOP, progress=False, log=logged.append
    )
    stamps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "points").iterdir()}
    again = run_sweep(
        ssp, points, tmp_path, workers=0, stop=STOP, progress=False, log=logged.append
    )
    assert "reusing 2 finished point(s) of 2" in logged[1]
    assert stamps == {p.name: p.stat().st_mtime_ns for p in (tmp_path / "points").iterdir()}
    pd.testing.assert_frame_equal(first, again)
    # another stop time is another result: nothing is reused
    logged.clear()
    longer = run_sweep(
        ssp, points, tmp_path, workers=0, stop=2 * STOP, progress=False, log=logged.append
    )
    assert not any("reusing" in line for line in logged)
    assert len(longer) == 2 and not math.isclose(longer["energy"][0], first["energy"][0])


def test_a_point_runs_like_the_master_with_its_overrides(ssp_dir, tmp_path):
    ssp = ssp_dir / f"{LOOP}.ssp"
    points = grid_points(parse_grid(["controller.Kp=280"]))
    summary = run_sweep(
        ssp, points, tmp_path, workers=0, stop=STOP, progress=False, keep_series=True
    )
    direct = run(ssp, sets=["controller.Kp=280"], stop=STOP)
    series = pd.read_parquet(tmp_path / "series" / "000000.parquet")
    np.testing.assert_array_equal(series.to_numpy(), direct.to_numpy())
    assert summary["max_current"][0] == summary_row(direct)["max_current"]


def test_a_sample_table_sweep_with_a_text_parameter_is_summarised(ssp_dir, tmp_path):
    """Points may set Boolean/String parameters; each row keeps its value as given."""
    table = tmp_path / "samples.csv"
    table.write_text("controller.Kp,command.profile\n300,0:1.0\n250,0:0.5; 2:1.0\n")
    summary = run_sweep(
        ssp_dir / f"{LOOP}.ssp",
        sample_points(table),
        tmp_path / "out",
        workers=0,
        stop=STOP,
        progress=False,
    )
    assert list(summary["command.profile"]) == ["0:1.0", "0:0.5; 2:1.0"]
    assert (summary["status"] == "ok").all()
    assert summary["steps"].tolist() == [1, 2]


def test_the_sweep_benchmark_reports_every_worker_count(ssp_dir):
    from harness.benchmarks.sweep_speed import measure

    rows = measure(ssp_dir / f"{LOOP}.ssp", ["controller.Ki=40,70"], workers=[0, 0], stop=1.0)
    assert [r["workers"] for r in rows] == [0, 0] and rows[0]["speedup"] == 1.0
    assert all(r["points"] == 2 and r["failed"] == 0 and r["wall_s"] > 0 for r in rows)
    assert all(0 < r["overlap"] <= 1.0 for r in rows)  # in this process: one point at a time


def test_bad_sweep_arguments_are_one_line_errors(ssp_dir, tmp_path, capsys):
    from harness.cli.main import main

    ssp = str(ssp_dir / f"{LOOP}.ssp")
    assert main(["sweep", ssp, "--out", str(tmp_path)]) == 2
    assert "give either --grid (repeatable) or --samples" in capsys.readouterr().err
    assert main(["sweep", ssp, "--grid", "Kp=1,2", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (
        "sma-cosim sweep: error: --grid 'Kp=1,2': parameter 'Kp' must be named component.variable"
    )
    missing = str(tmp_path / "none.csv")
    assert main(["sweep", ssp, "--samples", missing, "--out", str(tmp_path)]) == 1
    assert f"{missing}: no such sample table" in capsys.readouterr().err


def test_a_stop_time_on_a_command_change_does_not_count_the_new_step(loop_results):
    """Issue 16, item 6: `--stop 100` (the command changes at 100 s) gave 1.5 % strain,
    `--stop 99.99` 0.002 %: the one sample of the new command was judged as settled."""
    from harness.sweeps.scalars import max_strain_error

    result = loop_results(LOOP)
    on_change = result[result["time"] <= 100.0 + 1e-9].copy()
    before = result[result["time"] <= 99.99 + 1e-9].copy()
    for frame in (on_change, before):
        frame.attrs = result.attrs
    assert on_change["command.command"].iloc[-1] != on_change["command.command"].iloc[-2]
    assert max_strain_error(on_change) == max_strain_error(before) < 0.1


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        (b"[]", "holds a JSON list, not a point's row"),
        (b"null", "holds a JSON NoneType"),
        (b"\xff\xfe\x00garbage", "unreadable (UnicodeDecodeError)"),
        (b'{"point": 0', "unreadable (JSONDecodeError)"),
    ],
)
def test_an_unreadable_point_file_is_run_again_and_named(ssp_dir, tmp_path, content, reason):
    """Issue 16, item 9: such a file aborted the resume without naming it."""
    ssp = ssp_dir / f"{LOOP}.ssp"
    points = grid_points(parse_grid(["controller.Ki=40,70"]))
    first = run_sweep(ssp, points, tmp_path, workers=0, stop=1.0, progress=False)
    broken = tmp_path / "points" / "000001.json"
    broken.write_bytes(content)
    logged = []
    again = run_sweep(ssp, points, tmp_path, workers=0, stop=1.0, progress=False, log=logged.append)
    assert any(str(broken) in line and reason in line for line in logged)
    assert "reusing 1 finished point(s) of 2" in " ".join(logged)
    pd.testing.assert_frame_equal(first.drop(columns="wall_s"), again.drop(columns="wall_s"))


def test_a_point_file_naming_another_point_is_not_a_second_row(ssp_dir, tmp_path):
    """Issue 16, item 9: a file whose `point` disagrees with its name gave duplicate rows."""
    ssp = ssp_dir / f"{LOOP}.ssp"
    points = grid_points(parse_grid(["controller.Ki=40,70"]))
    run_sweep(ssp, points, tmp_path, workers=0, stop=1.0, progress=False)
    folder = tmp_path / "points"
    (folder / "000001.json").write_bytes((folder / "000000.json").read_bytes())
    logged = []
    again = run_sweep(ssp, points, tmp_path, workers=0, stop=1.0, progress=False, log=logged.append)
    assert any("000001.json: its point field is 0, not 1" in line for line in logged)
    assert list(again["point"]) == [0, 1] and list(again["controller.Ki"]) == [40.0, 70.0]


@pytest.mark.parametrize(
    ("argv", "culprit"),
    [
        (["--grid", "nosuch.Kp=1,2"], "swept nosuch.Kp: unknown component 'nosuch'"),
        (["--grid", "controller.nosuch=1,2"], "controller has no parameter 'nosuch'"),
        (["--grid", "controller.Kp=a,b"], "controller.Kp: 'a' is not a number"),
        (["--grid", "daq.seed=1,4294967301"], "outside the 32-bit Integer range"),
        (["--grid", "controller.Kp=1", "--plot-metric", "nosuch"], "--plot-metric 'nosuch'"),
        (["--grid", "controller.Kp=1", "--plot", "{t}/x.bmp"], "unknown figure format"),
        (["--grid", "controller.Kp=1", "--stop", "1e-9"], "the run would have no step"),
        (["--grid", "controller.Kp=1", "--stop", "1e9"], "a run takes at most"),
    ],
)
def test_a_bad_sweep_is_refused_before_any_point_runs(
    ssp_dir, tmp_path, capsys, monkeypatch, argv, culprit
):
    """Issue 16, item 13: these marked every point failed and exited 0 (or ran first)."""
    from harness.cli.main import main
    from harness.sweeps import execute

    def no_point(*args, **kwargs):
        raise AssertionError("a point ran")

    monkeypatch.setattr(execute, "run_point", no_point)
    out = tmp_path / "sweep"
    argv = [a.format(t=tmp_path) for a in argv]
    rc = main(["sweep", str(ssp_dir / f"{LOOP}.ssp"), *argv, "--out", str(out), "--workers", "0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc in (1, 2) and len(err) == 1 and culprit in err[0], err
    assert not out.exists()


def test_points_on_lent_instances_equal_fresh_runs_even_after_a_failed_point(ssp_dir, tmp_path):
    """Issue 16, item 8: a sweep lends each component's instance to every point after an
    fmi2Reset (flat memory); that must not change any point's result, bit for bit, also
    after a point whose initialisation failed."""
    ssp = ssp_dir / f"{LOOP}.ssp"
    axes = [f"wire.length=-1,{WIRE['length']}", "controller.Kp=280,320", "daq.seed=3,4"]
    points = grid_points(parse_grid(axes))
    summary = run_sweep(
        ssp, points, tmp_path, workers=0, stop=STOP, progress=False, keep_series=True
    )
    assert list(summary["status"]) == ["failed"] * 4 + ["ok"] * 4
    for p in points[4:]:
        direct = run(ssp, sets=p.sets(), stop=STOP)
        series = pd.read_parquet(tmp_path / "series" / f"{p.index:06d}.parquet")
        np.testing.assert_array_equal(series.to_numpy(), direct.to_numpy())


def test_a_sweep_process_neither_keeps_unpacked_files_nor_instances(ssp_dir, tmp_path, monkeypatch):
    """Cheap guard against a per-point leak: after a serial sweep nothing it unpacked or
    instantiated is left, and the points reused one instance per component."""
    from harness.sweeps import execute

    made = []
    original = execute._LentInstance.__init__

    def counting(self, *args, **kwargs):
        made.append(args[1])
        original(self, *args, **kwargs)

    monkeypatch.setattr(execute._LentInstance, "__init__", counting)
    points = grid_points(parse_grid(["controller.Kp=250,280,320"]))
    run_sweep(ssp_dir / f"{LOOP}.ssp", points, tmp_path, workers=0, stop=1.0, progress=False)
    assert sorted(made) == ["command", "controller", "daq", "load", "wire"]  # 5, not 15
    assert execute._UNPACKED == {}


def _captured_axes(monkeypatch):
    from harness.sweeps import plot as sweep_plot

    figures = []
    monkeypatch.setattr(sweep_plot, "save_figure", lambda fig, png, **kw: figures.append(fig))
    return figures


def test_the_heat_map_marks_unsettled_points_so_they_do_not_read_as_the_best(monkeypatch, tmp_path):
    import pandas as pd

    from harness.sweeps import plot_summary

    figures = _captured_axes(monkeypatch)
    summary = pd.DataFrame(
        {
            "controller.Kp": [100.0, 100.0, 300.0, 300.0],
            "controller.Ki": [30.0, 55.0, 30.0, 55.0],
            "status": ["ok"] * 4,
            "unsettled": [2, 0, 1, 0],
            "max_overshoot": [0.1, 5.0, 0.2, 9.0],  # the unsettled ones look best
        }
    )
    plot_summary(summary, ["controller.Kp", "controller.Ki"], "max_overshoot", tmp_path / "h.png")
    ax = figures[-1].axes[0]
    marked = [t.get_text() for t in ax.texts if "unsettled" in t.get_text()]
    assert len(marked) == 2
    assert sum(1 for p in ax.patches if p.get_hatch()) == 2
    plot_summary(summary.iloc[:2], ["controller.Ki"], "max_overshoot", tmp_path / "l.png")
    legend = [t.get_text() for t in figures[-1].axes[0].get_legend().get_texts()]
    assert any(text.startswith("unsettled") for text in legend)


def test_a_summary_of_points_no_worker_could_run_lists_them_as_failed(tmp_path):
    from harness.sweeps.store import PointStore

    rows = [  # the rows run_dask records when a worker cannot run a point at all
        {"point": i, "controller.Ki": ki, "status": "failed", "error": "worker: ImportError: x"}
        for i, ki in enumerate((40.0, 70.0))
    ]
    summary = PointStore(tmp_path).summary(rows, ["point", "controller.Ki", "status", "error"])
    assert list(summary["status"]) == ["failed", "failed"]
    assert summary["wall_s"].isna().all()
    assert (tmp_path / "summary.parquet").is_file()
