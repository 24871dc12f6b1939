"""NARMA-L2: the training pipeline (reproducibility, held-out prediction error), the FMU's
control law against a direct numpy evaluation of the trained networks, bad weight files.

The training tests use a small, fast configuration (random steps only, 210 s, 40 epochs);
they check properties that hold whatever the plant's calibration, not weight values."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus._runtime import ParameterError
from fmus.controllers import narma as fmu_narma
from harness.master.fmi_host import FmuCallError, SlaveInstance
from harness.narma import data, network, pipeline, train

SMALL = pipeline.TrainingConfig(
    dataset=data.DataConfig(seed=3, with_ramp=False, aprbs_duration=210.0, aprbs_stride=4),
    epochs=40,
)
#: Held-out one-step-ahead MSE must be below this fraction of persistence's (y(k+d) = y(k)).
PREDICTION_BOUND = 0.25


@pytest.fixture(scope="module")
def records(fmu_dir):
    return data.generate(fmu_dir, SMALL.dataset)


@pytest.fixture(scope="module")
def small_examples(records):
    return data.examples(records, "strain", SMALL.n_y, SMALL.n_u, SMALL.tap)


@pytest.fixture(scope="module")
def trained(records, tmp_path_factory):
    out = tmp_path_factory.mktemp("narma")
    outcome = pipeline.train_feedback(records, "strain", SMALL, out, out)
    return outcome, json.loads(outcome.path.read_text())


def test_analytic_jacobian_equals_finite_differences():
    layout = network.Layout(n_in=5)
    rng = np.random.default_rng(0)
    theta = layout.initial(rng)
    x, u_next, target = rng.normal(size=(9, 5)), rng.normal(size=9), rng.normal(size=9)
    numeric = np.empty((9, layout.size))
    for i in range(layout.size):
        d = np.zeros(layout.size)
        d[i] = 1e-6
        numeric[:, i] = (
            network.residuals(layout, theta + d, x, u_next, target)
            - network.residuals(layout, theta - d, x, u_next, target)
        ) / 2e-6
    assert np.allclose(network.jacobian(layout, theta, x, u_next), numeric, atol=1e-8)


def test_same_seed_gives_identical_weights_and_another_seed_does_not(small_examples):
    train_ex, _ = small_examples
    a = train.train(train_ex, 15, seed=7)
    b = train.train(train_ex, 15, seed=7)
    c = train.train(train_ex, 15, seed=8)
    assert np.array_equal(a.theta, b.theta)
    assert not np.array_equal(a.theta, c.theta)


def test_an_epoch_is_one_levenberg_marquardt_iteration(small_examples):
    model = train.train(small_examples[0], 12, seed=1)
    assert model.epochs == 12
    assert model.nfev >= 12  # LM may evaluate residuals several times per iteration
    assert model.stop == "12 epochs done"


def test_held_out_prediction_error_is_well_below_persistence(trained):
    outcome, weights = trained
    valid = outcome.figures["validation"]
    assert valid["examples"] > 1000
    assert valid["mse"] < PREDICTION_BOUND * valid["mse_persistence"], valid
    assert weights["training"]["errors"]["validation"]["mse"] == valid["mse"]
    assert outcome.png.is_file()


def test_validation_blocks_never_overlap_training_windows(small_examples):
    train_ex, valid_ex = small_examples
    block = data.BLOCK

    def blocks(ex):
        return set((ex.time // block).astype(int).tolist())

    assert blocks(train_ex).isdisjoint(blocks(valid_ex))
    assert all(b % 4 == 3 for b in blocks(valid_ex))


def _numpy_law(weights: dict, y_hist: list[float], u_hist: list[float], command: float):
    """u(k+1) from the networks evaluated with numpy on the FMU's 100 Hz histories."""
    layout, theta = network.from_json(weights)
    n = weights["normalisation"]
    tap, n_y, n_u = weights["tap"], weights["n_y"], weights["n_u"]
    ys = [(y_hist[i * tap] - n["y_center"]) / n["y_scale"] for i in range(n_y)]
    us = [
        (np.mean(u_hist[i * tap : (i + 1) * tap]) - n["u_center"]) / n["u_scale"]
        for i in range(n_u)
    ]
    f, g = network.evaluate(layout, theta, np.array([ys + us]))
    sign = weights["g_sign"]
    g_used = sign * max(sign * g[0], fmu_narma.DEFAULTS["g_min"])
    u = n["u_center"] + n["u_scale"] * ((command - n["y_center"]) / n["y_scale"] - f[0]) / g_used
    return min(max(u, 100.0), 650.0)


def test_fmu_control_law_equals_numpy_evaluation_of_the_trained_networks(fmu_dir, trained):
    outcome, weights = trained
    rng = np.random.default_rng(5)
    tap = weights["tap"]
    y_hist = [0.0] * ((weights["n_y"] - 1) * tap + 1)
    u_hist = [100.0] * (weights["n_u"] * tap)
    with SlaveInstance(fmu_dir / "NarmaL2.fmu", "narma") as fmu:
        fmu.initialize(weights=str(outcome.path), feedback="strain")
        for k in range(300):
            command = 1.5 if k < 150 else 0.5
            y = float(np.clip(0.01 * k + rng.normal(0.0, 0.05), 0.0, 3.0))
            y_hist = [y, *y_hist[:-1]] if k else [y] * len(y_hist)  # FMU fills at sample 0
            expected = _numpy_law(weights, y_hist, u_hist, command)
            fmu.set(command=command, measurement=y)
            fmu.step(k * 0.01, 0.01)
            got = fmu.get("current_command")[0]
            assert math.isclose(got, expected, rel_tol=1e-9, abs_tol=1e-9), (k, got, expected)
            u_hist = [got, *u_hist[:-1]]


def test_committed_weight_files_load_for_their_feedback():
    for feedback in fmu_narma.FEEDBACKS:
        weights = fmu_narma.load_weights(fmu_narma.weights_name(feedback), feedback)
        assert weights.feedback == feedback
        assert weights.sample_time == fmu_narma.DEFAULTS["sample_time"]


def _write(tmp_path: Path, name: str, content: str) -> str:
    path = tmp_path / name
    path.write_text(content)
    return str(path)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (None, "not found"),
        ("{not json", "unreadable or not JSON"),
        ({"feedback": "power"}, "trained for power feedback, but this controller is set up"),
        ({"format_version": 99}, "format_version 99 is not supported"),
        ({"f": {"W1": [[1.0]], "b1": [0.0], "W2": [1.0], "b2": 0.0}}, "f.W1[0] must be a list"),
        ({"g_sign": 0.5}, "g_sign = 0.5 must be 1 or -1"),
    ],
)
def test_bad_weight_files_fail_initialisation_naming_file_and_mismatch(
    fmu_dir, tmp_path, change, expected
):
    good = json.loads((Path(fmu_narma.WEIGHTS_DIR) / fmu_narma.weights_name("strain")).read_text())
    if change is None:
        path = str(tmp_path / "missing.json")
    elif isinstance(change, str):
        path = _write(tmp_path, "broken.json", change)
    else:
        path = _write(tmp_path, "bad.json", json.dumps({**good, **change}))
    with SlaveInstance(fmu_dir / "NarmaL2.fmu", "bad") as f, pytest.raises(FmuCallError) as err:
        f.initialize(weights=path, feedback="strain")
    assert path in err.value.detail
    assert expected in err.value.detail


def test_weights_of_another_feedback_are_refused_by_name():
    with pytest.raises(ParameterError, match=r"trained for strain feedback.*set up for power"):
        fmu_narma.NarmaL2({"weights": fmu_narma.weights_name("strain"), "feedback": "power"})


@settings(max_examples=60, deadline=None)
@given(
    commands=st.lists(st.floats(-5.0, 10.0), min_size=5, max_size=40),
    measurements=st.lists(st.floats(-1.0, 4.0), min_size=5, max_size=40),
)
def test_current_stays_within_100_and_650_mA_and_state_round_trips(commands, measurements):
    model = fmu_narma.NarmaL2()
    saved = None
    for k, (r, y) in enumerate(zip(commands, measurements, strict=False)):
        out = model.step({"command": r, "measurement": y}, 0.01)
        assert 100.0 <= out["current_command"] <= 650.0
        if k == 2:
            saved = model.get_state()
            replay = [(r2, y2) for r2, y2 in zip(commands[3:], measurements[3:], strict=False)]
    if saved is None:
        return
    expected = model.get_state()
    model.set_state(saved)
    for r, y in replay:
        model.step({"command": r, "measurement": y}, 0.01)
    assert model.get_state() == expected


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["train-narma"], "give --feedback strain|resistance|power (repeatable) or --all"),
        (["train-narma", "--all", "--epochs", "0"], "--epochs 0: must be > 0"),
    ],
)
def test_train_narma_cli_reports_bad_input_in_one_line(capsys, argv, expected):
    from harness.cli.main import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"sma-cosim train-narma: error: {expected}"


def test_a_second_fmu_instance_reads_weights_from_its_own_resources(fmu_dir, tmp_path):
    """Python caches the FMU's modules by name: after the first unpacked copy is removed,
    an instance unpacked elsewhere must still find the weight files in its own resources."""
    import shutil

    from fmpy import extract

    first = extract(str(fmu_dir / "NarmaL2.fmu"), unzipdir=str(tmp_path / "first"))
    with SlaveInstance(fmu_dir / "NarmaL2.fmu", "first", unzip_dir=first) as fmu:
        fmu.initialize()
    shutil.rmtree(first)
    second = extract(str(fmu_dir / "NarmaL2.fmu"), unzipdir=str(tmp_path / "second"))
    with SlaveInstance(fmu_dir / "NarmaL2.fmu", "second", unzip_dir=second) as fmu:
        fmu.initialize()
        fmu.set(command=1.5, measurement=0.0)
        fmu.step(0.0, 0.01)
        assert fmu.get("current_command")[0] == 650.0  # far below the command: full current
