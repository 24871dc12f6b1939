"""Controller FMUs through fmpy; the gain design and fitting commands."""

import math
from pathlib import Path

import pytest

from fmus.controllers.command import THESIS_PROFILES
from fmus.controllers.pi import PIController
from fmus.sma_wire.model import LOAD_CASES_KG
from harness.analysis.gain_design import design_pi
from harness.analysis.inverse_models import write_parameter_sets
from harness.cli.main import main
from harness.master.fmi_host import FmuCallError, SlaveInstance
from harness.ssp import ssv

PARAMETER_SETS = Path(__file__).resolve().parents[2] / "ssp" / "parameters"


@pytest.mark.parametrize(
    ("fmu", "params", "expected"),
    [
        ("PI", {"Kp": math.nan}, "parameter Kp = nan"),
        ("PI", {"Ki": math.nan}, "parameter Ki = nan"),
        ("PI", {"output_min": 700.0}, "output_min = 700.0 mA must be below output_max"),
        ("PI", {"sample_time": 0.0}, "parameter sample_time = 0.0 s"),
        ("PI", {"sample_time": -0.01}, "parameter sample_time = -0.01 s"),
        ("PIFeedForward", {"Kff": math.inf}, "parameter Kff = inf"),
        ("CommandSource", {"profile": "0:1; 50:2; 20:0"}, "'20:0': time 20 s does not increase"),
        ("CommandSource", {"profile": "0:1; 50:abc"}, "'50:abc' is not 'time:value'"),
        ("CommandMap", {"c3": math.nan}, "parameter c3 = nan"),
    ],
)
def test_bad_parameters_fail_initialisation_naming_them(fmu_dir, fmu, params, expected):
    with SlaveInstance(fmu_dir / f"{fmu}.fmu", "bad") as f, pytest.raises(FmuCallError) as err:
        f.initialize(**params)
    assert expected in err.value.detail


def test_pi_fmu_matches_its_model_sample_for_sample(fmu_dir):
    model = PIController({"Kp": 100.0, "Ki": 99.0})
    with SlaveInstance(fmu_dir / "PI.fmu", "pi") as fmu:
        fmu.initialize(Kp=100.0, Ki=99.0)
        for k in range(500):
            inputs = {"command": 6.0 if k < 250 else 2.0, "measurement": 0.02 * k}
            fmu.set(**inputs)
            fmu.step(k * 0.01, 0.01)
            expected = model.step(inputs, 0.01)["current_command"]
            assert fmu.get("current_command")[0] == expected


@pytest.mark.parametrize("name", list(THESIS_PROFILES))
def test_command_source_fmu_outputs_the_thesis_profile_at_every_point(fmu_dir, name):
    profile, stop = THESIS_PROFILES[name]
    levels = [(float(a), float(b)) for a, b in (tok.split(":") for tok in profile.split(";"))]
    with SlaveInstance(fmu_dir / "CommandSource.fmu", "cmd") as fmu:
        fmu.initialize(profile=profile)
        for k in range(round(stop / 0.01)):
            t = (k + 1) * 0.01
            fmu.step(k * 0.01, 0.01)
            expected = [v for time, v in levels if time <= t + 1e-9][-1]
            assert fmu.get("command")[0] == expected


def test_design_pi_reproduces_the_thesis_power_gains():
    assert design_pi("power", 100.0, 0.05).ki == pytest.approx(49.0, abs=1.0)
    assert design_pi("power", 100.0, 0.1).ki == pytest.approx(99.0, abs=2.0)


def test_design_pi_command_reports_designed_and_thesis_gains(capsys):
    assert main(["design-pi"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {(ln.split()[0], float(ln.split()[3])): ln.split() for ln in lines[1:]}
    assert len(rows) == 6
    strain = rows[("strain", 0.025)]
    assert float(strain[4]) == pytest.approx(design_pi("strain", 300.0, 0.025).ki, abs=0.005)
    assert float(strain[5]) == 55.0 and float(strain[6]) == pytest.approx(58.34 / 55, abs=1e-3)
    assert float(rows[("resistance", 0.05)][5]) == 70.0
    assert main(["design-pi", "--kp", "nan"]) == 1


def test_committed_parameter_sets_are_a_fresh_fit_of_the_plant(wire_fmu, tmp_path):
    written = write_parameter_sets(wire_fmu, tmp_path, "140MPa", {"mass": LOAD_CASES_KG[140]})
    for path in written:
        fresh, committed = ssv.read(path), ssv.read(PARAMETER_SETS / path.name)
        assert fresh.keys() == committed.keys(), path.name
        for key, value in fresh.items():
            assert committed[key] == pytest.approx(value, rel=1e-9, abs=1e-9), (path.name, key)
