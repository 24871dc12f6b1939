"""Controller, command-source and command-map models driven directly."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus._runtime import ParameterError
from fmus.controllers.command import THESIS_PROFILES, CommandSource, parse_profile
from fmus.controllers.command_map import STRAIN_RANGE, STRAIN_TO_RESISTANCE, CommandMap
from fmus.controllers.inverse import BranchInverse
from fmus.controllers.pi import FEEDFORWARD_DEFAULTS, PIController, PIFeedForward
from fmus.sma_wire.model import DEFAULTS as WIRE
from fmus.sma_wire.model import SmaWire
from harness.ssp import ssv

PARAMETER_SETS = Path(__file__).resolve().parents[2] / "ssp" / "parameters"
WIDE = {"output_min": -1e9, "output_max": 1e9}


def reference_pi(errors, kp, ki, ts, method, start=0.0):
    """A textbook discrete PI, written independently of the FMU's model."""
    integral, previous, out = start, 0.0, []
    for e in errors:
        if method == 1:
            integral += ki * ts * e
        elif method == 2:
            integral += ki * ts * (e + previous) / 2
        out.append(kp * e + integral)
        if method == 0:
            integral += ki * ts * e
        previous = e
    return out


def run_pi(controller, errors, dt=0.01):
    out = []
    for e in errors:
        out.append(controller.step({"command": e, "measurement": 0.0}, dt)["current_command"])
    return out


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(min_value=-5.0, max_value=5.0), min_size=1, max_size=200),
    st.sampled_from([0, 1, 2]),
    st.floats(min_value=0.0, max_value=500.0),
    # no gain so small that Ki Ts e / 2 is subnormal: halving there rounds, and where it
    # happens (before or after the product) decides the last bit
    st.one_of(st.just(0.0), st.floats(min_value=1e-6, max_value=200.0)),
)
def test_pi_output_equals_a_reference_discrete_pi(errors, method, kp, ki):
    pi = PIController({"Kp": kp, "Ki": ki, "integrator_method": method, **WIDE})
    ours = run_pi(pi, errors)
    assert ours == reference_pi(errors, kp, ki, 0.01, method)  # bit for bit


def test_pi_saturates_at_its_limits():
    errors = list(np.sin(np.linspace(0, 20, 2000)) * 5.0)
    pi = PIController({"Kp": 300.0, "Ki": 55.0})
    ours = run_pi(pi, errors)
    reference = np.clip(reference_pi(errors, 300.0, 55.0, 0.01, 0), 0.0, 650.0)
    assert min(ours) == 0.0 and max(ours) == 650.0
    assert ours == list(reference)


def _time_in_saturation_after_command_drop(anti_windup: bool) -> float:
    """Static plant y = 0.014 %/mA * u; an unreachable command winds the integrator up."""
    pi = PIController({"anti_windup": anti_windup})
    y = 0.0
    for _ in range(3000):  # 30 s asking for 20 % strain: saturated at 650 mA
        u = pi.step({"command": 20.0, "measurement": y}, 0.01)["current_command"]
        y = 0.014 * u
    for k in range(20000):
        u = pi.step({"command": 1.0, "measurement": y}, 0.01)["current_command"]
        y = 0.014 * u
        if u < 650.0:
            return k * 0.01
    return math.inf


def test_anti_windup_recovers_from_saturation_faster():
    off = _time_in_saturation_after_command_drop(False)
    on = _time_in_saturation_after_command_drop(True)
    assert on < 0.05 < 10.0 < off  # measured: leaves saturation at once vs after many s


def test_positive_feedback_reverses_the_error():
    negative = PIController({"Ki": 0.0, **WIDE})
    positive = PIController({"Ki": 0.0, "positive_feedback": True, **WIDE})
    inputs = {"command": 27.5, "measurement": 28.0}
    assert negative.step(inputs, 0.01)["current_command"] == pytest.approx(-150.0)
    assert positive.step(inputs, 0.01)["current_command"] == pytest.approx(150.0)


def test_controller_samples_do_not_depend_on_the_communication_step():
    coarse, fine = PIController(), PIController()
    for k in range(300):
        inputs = {"command": 1.5 if k < 150 else 0.5, "measurement": 0.001 * k}
        a = coarse.step(inputs, 0.01)
        for _ in range(10):
            b = fine.step(inputs, 0.001)
        assert a == b


def test_feedforward_adds_kff_times_the_branch_inverse_before_saturation():
    ff = PIFeedForward({"Kp": 0.0, "Ki": 0.0})
    inverse = BranchInverse.from_params(FEEDFORWARD_DEFAULTS)
    out = ff.step({"command": 6.0, "measurement": 0.0}, 0.01)["current_command"]
    assert out == pytest.approx(0.8 * inverse(6.0, True))
    assert out == pytest.approx(0.8 * np.polyval([-0.08932, 2.035, -18.82, 128.7, 68.97], 6.0))


@pytest.mark.parametrize(
    ("positive", "commands", "heating"),
    [
        (False, [1.5, 2.5], True),
        (False, [2.5, 1.0], False),
        (False, [2.5, 2.5], True),
        (True, [27.5, 26.5], True),
        (True, [25.5, 27.5], False),
    ],
)
def test_branch_follows_the_direction_of_the_command_change(positive, commands, heating):
    ff = PIFeedForward({"positive_feedback": positive})
    for c in commands:
        ff.step({"command": c, "measurement": c}, 0.01)
    assert ff.heating is heating


def _quasi_static(currents):
    wire = SmaWire()
    return [wire.step({"current": i}, 1.0) for i in currents]


@pytest.mark.parametrize("variable", ["strain", "resistance"])
def test_fitted_inverse_models_return_the_current_within_5_percent(variable):
    inverse = BranchInverse.from_params(
        ssv.read(PARAMETER_SETS / f"feedforward_{variable}_140MPa.ssv")
    )
    current = np.linspace(0.0, 610.0, 6101)
    rows = _quasi_static(current)
    x = np.array([r["austenite_fraction"] for r in rows])
    keep = (x >= 0.1) & (x <= 0.9)
    estimate = np.array([inverse(r[variable], True) for r, k in zip(rows, keep, strict=True) if k])
    assert np.max(np.abs(estimate - current[keep]) / current[keep]) < 0.05


def test_thesis_power_inverse_returns_the_current_within_5_percent():
    inverse = BranchInverse.from_params(FEEDFORWARD_DEFAULTS)
    current = np.linspace(0.0, 610.0, 6101)
    power = np.array([r["power"] for r in _quasi_static(current)])
    keep = (power >= 1.0) & (power <= 9.0)
    estimate = np.array([inverse(p, True) for p in power[keep]])
    assert np.max(np.abs(estimate - current[keep]) / current[keep]) < 0.05


def _thesis_value(profile: str, t: float) -> float:
    points = [(float(a), float(b)) for a, b in (tok.split(":") for tok in profile.split(";"))]
    return [v for time, v in points if time <= t + 1e-9][-1]


@pytest.mark.parametrize("name", list(THESIS_PROFILES))
def test_command_source_reproduces_the_thesis_profiles_at_every_sample(name):
    profile, stop = THESIS_PROFILES[name]
    source = CommandSource({"profile": profile})
    values = [source.step({}, 0.0)["command"]]
    values += [source.step({}, 0.01)["command"] for _ in range(round(stop / 0.01))]
    expected = [_thesis_value(profile, k * 0.01) for k in range(len(values))]
    assert values == expected


def test_triangle_ramps_at_0_22_per_second_to_its_peak_and_back():
    source = CommandSource({"mode": "triangle"})
    values = np.array([source.step({}, 1.0)["command"] for _ in range(5600)])
    slopes = np.diff(values)
    rising = slopes[: int(610 / 0.22) - 1]
    assert np.allclose(rising, 0.22, rtol=1e-9)
    assert values.max() == pytest.approx(610.0, abs=0.22)
    assert values[-1] == 0.0


@pytest.mark.parametrize(
    ("profile", "token"),
    [
        ("0:1; 50:x", "50:x"),
        ("0:1; 50:2; 40:3", "40:3"),
        ("0:1; 50", "50"),
        ("5:1", "5:1"),
        ("0:1; 10:nan", "10:nan"),
    ],
)
def test_malformed_profiles_are_refused_quoting_the_token(profile, token):
    with pytest.raises(ParameterError, match=f"'{token}'"):
        parse_profile(profile)


@pytest.mark.parametrize(
    ("cls", "params", "name"),
    [
        (PIController, {"output_min": 700.0}, "output_min"),
        (PIController, {"integrator_method": 3}, "integrator_method"),
        (PIFeedForward, {"inverse_min": 10.0}, "inverse_min"),
        (CommandSource, {"mode": "square"}, "mode"),
        (CommandMap, {"input_min": 5.0}, "input_min"),
    ],
)
def test_inconsistent_parameters_are_refused_naming_them(cls, params, name):
    with pytest.raises(ParameterError, match=name):
        cls(params)


def test_command_map_is_the_thesis_strain_to_resistance_polynomial():
    cmap = CommandMap()
    for strain in (0.0, 1.0, 2.5):
        expected = np.polyval(STRAIN_TO_RESISTANCE[::-1], strain)
        assert cmap.step({"input": strain}, 0.01)["output"] == pytest.approx(expected)
    top = cmap.step({"input": 5.0}, 0.01)["output"]
    assert top == pytest.approx(np.polyval(STRAIN_TO_RESISTANCE[::-1], STRAIN_RANGE[1]))
    assert STRAIN_RANGE[1] == WIRE["strain_max"]


def _power_branches(strain):
    """Power on the heating and the cooling branch of a quasi-static ramp, at `strain`."""
    current = np.linspace(0.0, 610.0, 3051)
    wire = SmaWire()
    heating = [wire.step({"current": i}, 1.0) for i in current]
    cooling = [wire.step({"current": i}, 1.0) for i in current[::-1]]

    def power_at(rows):
        s = np.array([r["strain"] for r in rows])
        p = np.array([r["power"] for r in rows])
        s, first = np.unique(s, return_index=True)
        return np.interp(strain, s, p[first])

    return power_at(heating), power_at(cooling)


def test_fitted_strain_to_power_map_is_the_midline_of_the_loop():
    cmap = CommandMap(ssv.read(PARAMETER_SETS / "map_strain_to_power_140MPa.ssv"))
    strain = np.linspace(0.1, 2.8, 100)
    hot, cold = _power_branches(strain)
    mapped = np.array([cmap.step({"input": s}, 0.0)["output"] for s in strain])
    assert np.all(cold < mapped) and np.all(mapped < hot)  # inside the hysteresis loop
    assert np.max(np.abs(mapped - (hot + cold) / 2)) < 0.2  # on its mid-line, W/m


def test_branch_map_follows_the_heating_branch_up_and_the_cooling_branch_down():
    cmap = CommandMap(ssv.read(PARAMETER_SETS / "map_strain_to_power_branches_140MPa.ssv"))
    strain = np.linspace(0.1, 2.8, 100)
    hot, cold = _power_branches(strain)
    up = np.array([cmap.step({"input": s}, 0.0)["output"] for s in strain])
    down = np.array([cmap.step({"input": s}, 0.0)["output"] for s in strain[::-1]])[::-1]
    assert np.max(np.abs(up - hot)) < 0.1  # W/m
    assert np.max(np.abs(down[:-1] - cold[:-1])) < 0.1  # the turn itself is still "up"
    # a held input keeps the branch it arrived on
    assert cmap.step({"input": 1.0}, 0.0)["output"] == cmap.step({"input": 1.0}, 0.0)["output"]
