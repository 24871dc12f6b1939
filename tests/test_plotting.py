"""Loop pictures a reader can read: named traces, units on every axis, and the DAQ's reading
drawn thin on top of the plant's true output so neither hides the other."""

import numpy as np
import pandas as pd

from harness.plotting import figure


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
