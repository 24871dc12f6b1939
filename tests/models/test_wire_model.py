"""The wire model class driven directly: dynamics, hysteresis, load dependence, stepping."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus._runtime import ParameterError
from fmus.sma_wire.model import BIAS_SPRING, DEFAULTS, LOAD_CASES_KG, SmaWire


def run(model: SmaWire, currents, dt: float) -> dict[str, np.ndarray]:
    rows = [model.step({"current": i, "force_ext": 0.0}, dt) for i in currents]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def test_reference_currents_are_the_thesis_currents_at_sigma_ref():
    wire = SmaWire()
    currents = wire.transformation_currents(DEFAULTS["sigma_ref"])
    for point in ("Mf", "Ms", "As", "Af"):
        assert currents[point] == pytest.approx(DEFAULTS[f"I_{point}"], rel=1e-12)


def test_strain_rises_at_most_at_the_activation_rate_limit():
    dt = 0.01
    out = run(SmaWire(), [650.0] * 200, dt)
    rate = np.diff(np.concatenate([[0.0], out["strain"]])) / dt
    assert rate.max() <= DEFAULTS["rate_heat"] + 1e-9
    assert rate.max() == pytest.approx(DEFAULTS["rate_heat"], rel=1e-6)  # the limit binds


def test_strain_falls_at_most_at_the_relaxation_rate_limit():
    dt = 0.01
    hot = SmaWire({"x0": 1.0})
    out = run(hot, [0.0] * 300, dt)
    start = hot.outputs(0.0)["strain"]
    rate = np.diff(np.concatenate([[DEFAULTS["strain_max"]], out["strain"]])) / dt
    assert -rate.max() >= -1e-9 and (-rate).max() <= DEFAULTS["rate_cool"] + 1e-9
    assert (-rate).max() == pytest.approx(DEFAULTS["rate_cool"], rel=1e-6)
    assert start < 1e-6  # it did cool down


#: The bare structure of spec 2.2: x frozen inside the loop, temperature following I at once.
BARE = {"minor_slope": 0.0, "tau_thermal": 0.0}


def _reverse_mid_transformation(params):
    """Heat quasi-statically to 450 mA, then return (wire, strain held, x, cooling crossing)."""
    wire = SmaWire(params)
    run(wire, np.linspace(0.0, 450.0, 4501), 1.0)
    x_mid = wire.x
    assert 0.2 < x_mid < 0.8
    i_m = (DEFAULTS["I_Ms"] + DEFAULTS["I_Mf"]) / 2
    a_m = 2 * math.log(99) / (DEFAULTS["I_Ms"] - DEFAULTS["I_Mf"])
    crossing = i_m + math.log(x_mid / (1 - x_mid)) / a_m  # where x_c(I) = x_mid
    return wire, wire.outputs(450.0)["strain"], crossing


def test_current_reversal_mid_transformation_holds_strain_until_the_cooling_branch():
    wire, held, crossing = _reverse_mid_transformation(BARE)
    out = run(wire, np.linspace(450.0, crossing + 2.0, 2000), 1.0)
    assert np.abs(out["strain"] - held).max() < 1e-12  # horizontal minor loop, no jump
    out = run(wire, np.linspace(crossing, crossing - 20.0, 200), 1.0)
    assert out["strain"][-1] < held - 0.1  # on the cooling branch it falls


def test_inside_the_loop_strain_creeps_with_current_at_the_minor_slope():
    wire, held, _ = _reverse_mid_transformation({})
    down = np.linspace(450.0, 430.0, 2001)  # 20 mA back into the loop, quasi-static
    out = run(wire, down, 1.0)
    # dx/dI = minor_slope * 4 x (1 - x): the logit of x falls by 4 * minor_slope per mA
    x = out["austenite_fraction"]
    logit = np.log(x / (1 - x))
    # from 2 mA in (the lagged temperature has turned by then) to 20 mA in
    expected = 4 * DEFAULTS["minor_slope"] * (down[200] - down[-1])
    assert logit[200] - logit[-1] == pytest.approx(expected, rel=1e-3)
    steps = np.abs(np.diff(np.concatenate([[held], out["strain"]])))
    assert steps.max() < 0.01  # no jump at the reversal (switching branches would jump ~1 %)


def test_temperature_lags_a_current_step_by_the_thermal_time_constant():
    wire = SmaWire()
    tau = DEFAULTS["tau_thermal"]
    run(wire, [400.0] * round(tau / 0.01), 0.01)  # one time constant
    assert wire.heat == pytest.approx(400.0**2 * (1 - math.exp(-1.0)), rel=1e-9)


def _loop(params) -> tuple[float, float, float]:
    """(max strain, half-strain current heating, cooling) of a quasi-static 0-610-0 ramp."""
    wire = SmaWire(params)
    up = np.linspace(0.0, 610.0, 6101)
    heat = run(wire, up, 1.0)
    cool = run(wire, up[::-1], 1.0)
    top = max(heat["strain"].max(), cool["strain"].max())
    half_h = float(np.interp(top / 2, heat["strain"], up))
    half_c = float(np.interp(top / 2, cool["strain"][::-1], up))
    return top, half_h, half_c


def test_transformation_currents_rise_with_stress_and_the_loop_narrows():
    loops = {mpa: _loop({"mass": kg}) for mpa, kg in LOAD_CASES_KG.items()}
    (_, h90, c90), (_, h140, c140), (_, h210, c210) = (loops[k] for k in (90, 140, 210))
    assert h90 < h140 < h210 and c90 < c140 < c210
    assert (h210 - c210) < (h90 - c90)
    for top, _, _ in loops.values():
        assert 2.9 <= top <= 3.0


def test_spring_sub_steps_of_50_ms_follow_a_slow_ramp_as_the_default_1_ms_do():
    """What lets the 800 mA spring ramps below run at 50 ms sub-steps."""
    currents = np.linspace(350.0, 650.0, 301)  # 1 mA/s through the transformation
    fine = run(SmaWire(BIAS_SPRING), currents, 1.0)
    coarse = run(SmaWire({**BIAS_SPRING, "max_substep": 0.05}), currents, 1.0)
    assert np.ptp(fine["strain"]) > 1.0  # the wire really transformed
    # 0.003 % strain apart at most, on the first second's jump from rest to 350 mA; 1e-6 %
    # once the current moves slowly
    assert np.max(np.abs(fine["strain"] - coarse["strain"])) < 0.005
    assert np.max(np.abs(fine["strain"][10:] - coarse["strain"][10:])) < 1e-4


def test_bias_spring_limits_the_strain_to_the_thesis_value_at_800_mA():
    wire = SmaWire({**BIAS_SPRING, "max_substep": 0.05})
    out = run(wire, np.linspace(0.0, 800.0, 1601), 1.0)
    assert out["strain"].max() == pytest.approx(2.6, abs=0.15)
    # the spring loads the wire harder as it contracts: 7.5 N at 3 % of 100 mm
    assert out["stress"][-1] > out["stress"][0]


def _strain_trace(params, dt: float) -> np.ndarray:
    """Strain every 10 ms of a current profile that changes every 0.5 s, stepped at dt."""
    profile = [0.0, 650.0, 400.0, 0.0, 500.0, 300.0]
    wire, trace = SmaWire(params), []
    per_sample = round(0.01 / dt)
    for level in profile:
        for _ in range(50):
            for _ in range(per_sample):
                last = wire.step({"current": level}, dt)["strain"]
            trace.append(last)
    return np.array(trace)


@pytest.mark.parametrize(
    "params", [BARE, {**BIAS_SPRING, **BARE}], ids=["dead weight", "bias spring"]
)
def test_bare_structure_does_not_depend_on_the_communication_step(params):
    # Inputs change only every 10 ms, so 1 ms and 10 ms steps see identical inputs.
    a, b = _strain_trace(params, 0.01), _strain_trace(params, 0.001)
    assert np.max(np.abs(a - b)) < 1e-9
    assert a.max() > 1.0  # the profile really moved the wire


def test_thermal_lag_converges_with_the_step():
    exact = _strain_trace({}, 0.0005)
    error = {dt: np.max(np.abs(_strain_trace({}, dt) - exact)) for dt in (0.01, 0.005)}
    assert error[0.01] < 0.02  # % strain at the thesis's 10 ms step
    assert error[0.01] / error[0.005] > 1.8  # first order: halving the step halves it


def test_external_force_stretches_the_wire_elastically():
    wire = SmaWire()
    free = wire.step({"current": 0.0, "force_ext": 0.0}, 0.01)
    pulled = wire.step({"current": 0.0, "force_ext": 1.0}, 0.01)
    area = math.pi * 0.2**2 / 4
    # cold wire: martensite modulus (x is ~1e-7 at 0 mA, from the sigmoid tails)
    assert pulled["strain"] == pytest.approx(-100 * 1.0 / (area * 28e3), rel=1e-5)
    assert pulled["stress"] == pytest.approx(free["stress"] + 1.0 / area, rel=1e-9)


@pytest.mark.parametrize(
    ("params", "names"),
    [
        ({"I_Mf": 460.0}, "I_Mf"),
        ({"I_As": 600.0}, "I_As"),
        ({"T_As": 120.0}, "T_As"),
        ({"R_A": 30.0}, "R_A"),
        ({"T_amb": 150.0}, "T_amb"),
        ({"lenght": 1.0}, "lenght"),
    ],
)
def test_inconsistent_parameters_are_refused_naming_them(params, names):
    with pytest.raises(ParameterError, match=names):
        SmaWire(params)


def test_state_round_trip_reproduces_the_continuation_exactly():
    wire = SmaWire(BIAS_SPRING)
    run(wire, np.linspace(0, 500, 300), 0.01)
    saved = wire.get_state()
    first = run(wire, np.linspace(500, 100, 100), 0.01)
    wire.set_state(saved)
    again = run(wire, np.linspace(500, 100, 100), 0.01)
    for name in first:
        assert np.array_equal(first[name], again[name])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(min_value=-900.0, max_value=900.0), min_size=1, max_size=60),
    st.sampled_from([0.001, 0.01, 0.1, 1.0]),
    st.sampled_from([{}, BIAS_SPRING, {"mass": 0.66}]),
)
def test_any_current_sequence_keeps_outputs_physical(currents, dt, params):
    wire = SmaWire(params)
    for current in currents:
        out = wire.step({"current": current, "force_ext": 0.0}, dt)
        assert all(math.isfinite(v) for v in out.values())
        assert 0.0 <= out["austenite_fraction"] <= 1.0
        assert out["strain"] <= DEFAULTS["strain_max"] + 1e-12
        heating = math.sqrt(wire.heat)  # the martensite line follows the temperature
        r_m = DEFAULTS["R_max"] + DEFAULTS["R_slope"] * (heating - DEFAULTS["I_As"])
        assert (
            min(DEFAULTS["R_A"], r_m) - 1e-9
            <= out["resistance"]
            <= max(DEFAULTS["R_A"], r_m) + 1e-9
        )
        assert out["power"] >= 0.0
