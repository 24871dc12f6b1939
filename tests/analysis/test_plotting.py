"""Loop pictures a reader can read: named traces, units on every axis, and the DAQ's reading
drawn thin on top of the plant's true output so neither hides the other."""

import numpy as np
import pandas as pd

from harness.analysis.plotting import figure


def _strain_run() -> pd.DataFrame:
    t = np.arange(0.0, 10.0, 0.01)
    command = np.where(t < 5, 1.5, 2.5)
    true = command * (1 - np.exp(-t))
    frame = pd.DataFrame(
        {
            "time": t,
            "command.command": command,
            "wire.strain": true,
            "daq.strain": true + 0.01 * np.sin(40 * t),
            "controller.current_command": 400 + 0 * t,
            "load.current": 399 + 0 * t,
        }
    )
    frame.attrs["connections"] = ["daq.strain -> controller.measurement"]
    return frame


def test_traces_have_names_a_person_would_write_and_axes_units():
    fig = figure(_strain_run(), "strain PI")
    strain, current = fig.axes
    assert [line.get_label() for line in strain.get_lines()] == [
        "true strain (wire)",
        "measured strain (DAQ)",
        "strain command",
    ]
    assert {line.get_label() for line in current.get_lines()} == {
        "load current",
        "current command",
    }
    assert strain.get_ylabel() == "strain (%)"
    assert current.get_ylabel() == "current (mA)" and current.get_xlabel() == "time (s)"


def test_measured_reading_is_drawn_thinner_on_top_of_the_true_output():
    strain = figure(_strain_run()).axes[0]
    true, measured, command = strain.get_lines()
    assert measured.get_zorder() > true.get_zorder()
    assert measured.get_linewidth() < true.get_linewidth()
    assert command.get_linestyle() == "--"


def test_the_characterisation_plot_draws_the_thesis_polynomials_only_over_their_ranges(
    monkeypatch, tmp_path
):
    """A spring ramp to 800 mA reaches 14 W/m and 3.2 %: beyond the thesis's fits (0-9.4
    W/m, 0-2.95 %), where the inverse power polynomial bends back below 0 mA."""
    from harness.analysis import characterisation as ch

    drawn = []
    monkeypatch.setattr(ch, "save_figure", lambda fig, png, **kw: drawn.append(fig))
    current = np.concatenate([np.linspace(0.0, 800.0, 400), np.linspace(800.0, 0.0, 400)])
    table = np.zeros(len(current), dtype=[(name, float) for name in ch.OUTPUTS])
    table["current"] = current
    table["strain"] = 3.2 * current / 800.0
    table["power"] = 14.0 * (current / 800.0) ** 2
    table["resistance"] = 28.0 - current / 400.0
    ch.plot(table, tmp_path / "ramp.png", "spring", measured=True)
    axes = drawn[0].axes
    (inverse,) = [line for line in axes[2].lines if "inverse" in line.get_label()]
    assert max(inverse.get_ydata()) <= ch.INVERSE_POWER_RANGE[1]
    assert min(inverse.get_xdata()) >= 0.0
    (mid_line,) = [line for line in axes[3].lines if "polynomial" in line.get_label()]
    assert max(mid_line.get_xdata()) <= ch.STRAIN_TO_RESISTANCE_RANGE[1]
    for line in axes[1].lines:  # measured resistance: only where V/I means something
        assert min(line.get_xdata()) >= ch.VALID_MIN_MA
