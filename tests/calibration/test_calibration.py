"""`sma-cosim calibrate` (harness/calibration): targets, recovery of known parameters from
step metrics and from a time series, and the resumable cache."""

import pandas as pd
import pytest

from harness.analysis.metrics import loop_metrics
from harness.calibration import TargetError, calibrate, parse_parameter
from harness.calibration.targets import read_metrics
from harness.master.algorithm import run
from harness.ssp.catalogue import PARAMETERS

LOOP = "strain_pi_ki55"
STOP = 60.0  # the 0 -> 1.5 % step and 10 s of the 1.5 -> 2.5 % step
THERMAL = str(PARAMETERS / "wire_thermal.ssv")


@pytest.fixture(scope="module")
def ssp_of(ssp_dir):
    return lambda loop: ssp_dir / f"{loop}.ssp"


def _truth(ssp_of, values: dict) -> pd.DataFrame:
    sets = [f"{k}={v!r}" for k, v in values.items()]
    return run(ssp_of(LOOP), ssv_files=[THERMAL], sets=sets, stop=STOP)


def _metric_targets(result: pd.DataFrame, path) -> None:
    rows = []
    for k, m in enumerate(loop_metrics(result), start=1):
        # settling times are left out: "the last time outside the 2 % band" jumps by
        # seconds when a response creeps along the band's edge (docs/calibration.md)
        rows += [(LOOP, k, "rise", m.rise_time), (LOOP, k, "overshoot", m.overshoot)]
    pd.DataFrame(rows, columns=["loop", "step", "metric", "value"]).to_csv(path, index=False)


def _fit(ssp_of, parameter: str, out, max_evaluations: int, **targets):
    """A quiet calibration of one parameter of LOOP on the thermal wire up to STOP."""
    return calibrate(
        [LOOP],
        [parameter],
        out=out,
        ssv_files=(THERMAL,),
        stop=STOP,
        max_evaluations=max_evaluations,
        ssp_of=ssp_of,
        plots=False,
        log=lambda _m: None,
        **targets,
    )


H_CONV = 70.0  # W/(m2 K), the "unknown" convection coefficient of the metric targets


@pytest.fixture(scope="module")
def h_conv_fit(ssp_of, tmp_path_factory):
    """A calibration of h_conv on step-metric targets made with H_CONV, cut short after 4
    evaluations (a budget cut stands for a kill: the same deterministic path, stopped
    early) and rerun with the full budget: what each finished, and the cache between."""
    folder = tmp_path_factory.mktemp("h_conv")
    out, parameter, targets = folder / "out", "wire.h_conv=60:120:95", folder / "targets.csv"
    _metric_targets(_truth(ssp_of, {"wire.h_conv": H_CONV}), targets)
    cache = out / "cache" / LOOP / "points"
    _fit(ssp_of, parameter, out, 4, metrics=targets)
    first = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    result = _fit(ssp_of, parameter, out, 40, metrics=targets)
    second = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    return result, out, first, second


def test_step_metric_targets_recover_a_perturbed_convection_coefficient(h_conv_fit):
    result, out, _, _ = h_conv_fit
    assert result.values["wire.h_conv"] == pytest.approx(H_CONV, rel=0.05)
    assert result.cost < result.initial_cost
    assert (out / "calibrated.ssv").is_file()
    assert "wire.h_conv" in (out / "report.md").read_text()


def test_a_rerun_reuses_the_finished_evaluations_of_an_interrupted_one(h_conv_fit):
    _, _, first, second = h_conv_fit
    assert len(first) >= 2
    assert set(first) <= set(second)
    assert all(second[name] == mtime for name, mtime in first.items())  # not run again
    assert len(second) > len(first)


def test_time_series_target_recovers_a_perturbed_heat_capacity(ssp_of, tmp_path):
    truth = 600.0
    result = _truth(ssp_of, {"wire.specific_heat": truth})
    measured = result.loc[::50, ["time", "wire.strain"]]  # every 0.5 s, as a DAQ export
    measured.to_csv(tmp_path / "measured.csv", index=False)
    series = [(LOOP, tmp_path / "measured.csv", 1.0)]
    fitted = _fit(ssp_of, "wire.specific_heat=450:840:800", tmp_path / "out", 40, series=series)
    assert fitted.values["wire.specific_heat"] == pytest.approx(truth, rel=0.05)


def test_bounds_may_not_leave_the_parameters_physical_range():
    with pytest.raises(TargetError, match="leave the parameter's physical range"):
        parse_parameter("wire.h_conv=0.5:100", [LOOP])
    spec = parse_parameter("wire.h_conv=60:120", [LOOP])
    assert (spec.low, spec.high, spec.initial) == (60.0, 120.0, 85.0)
    with pytest.raises(TargetError, match="no component"):
        parse_parameter("mechanism.stroke_loss", [LOOP])


def test_table9_targets_name_the_thesis_steps_by_their_commands():
    from harness.calibration import _steps

    path = PARAMETERS.parents[1] / "harness" / "calibration" / "table9.csv"
    loops = {"strain_pi_ki55", "strain_pi_ki110", "strain_piff"}
    targets = read_metrics(path, lambda lp: _steps(lp)[0], only=loops)
    assert len(targets) == 48  # 3 controllers x 4 steps x 4 metrics
    assert {t.step for t in targets} == {1, 2, 3, 4}
    rise = {(t.loop, t.step): t.value for t in targets if t.metric == "rise"}
    assert rise[("strain_pi_ki55", 4)] == 30.0


def test_a_bad_target_row_is_refused_naming_the_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("loop,step,metric,value\nstrain_pi_ki55,7 -> 9,rise,3\n")
    from harness.calibration import _steps

    with pytest.raises(TargetError, match=r"line 2: the loop has no step"):
        read_metrics(path, lambda lp: _steps(lp)[0])
    path.write_text("loop,step,metric,value\nstrain_pi_ki55,1,speed,3\n")
    with pytest.raises(TargetError, match=r"line 2: metric 'speed'"):
        read_metrics(path, lambda lp: _steps(lp)[0])


# --- the shipped parameter sets on Table 9 (docs/calibration.md) ------------------------

HYPOTHESIS = PARAMETERS / "bench_hypothesis.ssv"
PHYSICAL = PARAMETERS / "bench_physical.ssv"


@pytest.fixture(scope="module")
def hypothesis_runs(ssp_of):
    """The three Table 9 loops, 250 s each, under bench_hypothesis.ssv (+ its PI companion
    on the two PI loops): run once."""
    from harness.calibration.references import run_loops

    return run_loops(ssp_of)


def _verdict(runs):
    from harness.calibration import acceptance

    return acceptance.judge({loop: loop_metrics(result) for loop, result in runs.items()})


def test_hypothesis_set_meets_the_factor_2_overshoot_and_steady_state_lines(hypothesis_runs):
    lines = _verdict(hypothesis_runs).lines
    for line in ("within a factor 2", "overshoot within 10 points", "steady-state error <= 2 %"):
        have, need, met = lines[line]
        assert met, f"{line}: {have} / {need}"


def test_hypothesis_set_meets_the_line_within_30_percent(hypothesis_runs):
    have, need, met = _verdict(hypothesis_runs).lines["within +-30 %"]
    assert met, f"{have} / {need} within +-30 %"


def test_standby_current_is_what_the_strain_feedforward_asks_at_zero_strain():
    """One source for 259.5 mA: the PI + FF's feed-forward (Kff times the inverse model's
    heating branch) at the 0 % the wire starts at; the PI set starts its integrator there."""
    from fmus.controllers.pi import PIFeedForward
    from harness.calibration.sets import PI_SETS
    from harness.ssp import ssv

    inverse = ssv.read(PARAMETERS / "feedforward_strain_140MPa.ssv")
    asked = PIFeedForward(inverse).feedforward(0.0)
    standby = ssv.read(HYPOTHESIS)["wire.standby_current"]
    assert standby == pytest.approx(asked, abs=0.05)
    assert ssv.read(PI_SETS["hypothesis"]) == {"controller.integrator_start": standby}


def test_hypothesis_runs_reproduce_their_committed_references(hypothesis_runs):
    from harness.calibration.references import failures

    bad = failures(hypothesis_runs)
    assert not bad, "\n".join(bad)


def test_physical_calibration_does_not_reach_the_factor_2_line(ssp_of):
    """The contradiction docs/calibration.md states: within the physical ranges, most rise
    and settling times after the first step are several times too fast."""
    from harness.calibration.references import run_loops

    verdict = _verdict(run_loops(ssp_of, files_of=lambda loop: [PHYSICAL]))
    have, need, met = verdict.lines["within a factor 2"]
    assert not met and have < need


def test_hypothesis_set_keeps_the_measured_characterisation():
    from harness.calibration import acceptance
    from harness.ssp import ssv

    numbers = acceptance.characterise(ssv.read(HYPOTHESIS))
    assert all(acceptance.characterisation_holds(numbers).values()), numbers
    # the spring case as the thesis's model has it (2.667 %, 24.79 Ohm/m at 800 mA)
    assert numbers["spring: max strain (%)"] == pytest.approx(2.667, abs=0.01)


def test_a_set_is_applied_to_a_loop_as_the_parameters_the_loop_has():
    from harness.calibration.tables import applicable
    from harness.ssp import ssv

    values = ssv.read(HYPOTHESIS)
    kept, dropped = applicable(values, "strain_narma")
    assert dropped == ["controller.error_scale"]
    assert kept["wire.thermal"] is True
    kept, dropped = applicable(values, "strain_pi_ki55")
    assert not dropped and kept == values


def test_generated_tables_replace_only_their_part_of_the_doc(tmp_path):
    from harness.calibration.tables import BEGIN, END, write_doc

    doc = tmp_path / "doc.md"
    doc.write_text(f"intro\n\n{BEGIN}\nold\n{END}\n\nafter\n")
    write_doc(doc, f"{BEGIN}\nnew\n{END}\n")
    assert doc.read_text() == f"intro\n\n{BEGIN}\nnew\n{END}\n\nafter\n"


def test_narma_set_is_the_hypothesis_bench_with_weights_retrained_on_it():
    from fmus.controllers.narma import load_weights
    from harness.calibration.narma_retrain import weights_for
    from harness.calibration.tables import applicable
    from harness.ssp import ssv

    narma = ssv.read(PARAMETERS / "bench_hypothesis_narma.ssv")
    weights = narma.pop("controller.weights")
    assert narma == applicable(ssv.read(HYPOTHESIS), "strain_narma")[0]
    assert weights == weights_for("bench_hypothesis")
    trained = load_weights(weights, "strain")  # a strain weight file the FMU resolves
    assert trained.feedback == "strain"


def test_the_hypothesis_companions_go_to_the_loops_whose_controller_needs_them():
    from harness.calibration.sets import NARMA_SETS, PI_SETS, hypothesis_files

    base = [HYPOTHESIS]
    assert hypothesis_files("strain_pi_ki55") == [*base, PI_SETS["hypothesis"]]
    assert hypothesis_files("resistance_pi_ki70") == [*base, PI_SETS["hypothesis"]]
    assert hypothesis_files("strain_piff") == base  # its feed-forward is its standby start
    assert hypothesis_files("strain_narma") == [*base, NARMA_SETS["hypothesis"]]
    assert hypothesis_files("characterisation") == base


def test_the_table9_figure_draws_a_panel_per_set_from_the_runs(hypothesis_runs, tmp_path):
    from harness.calibration.table9_figure import plot

    metrics = {loop: loop_metrics(result) for loop, result in hypothesis_runs.items()}
    png = tmp_path / "table9.png"
    plot({"hypothesis": metrics, "copy": metrics}, png)
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
