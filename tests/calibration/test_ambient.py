"""A warmer ambient needs less current for the same strain, whether the ambient is the
wire's T_amb parameter or a disturbance fed into its T_amb_offset input (closed loop,
through the FMUs)."""

from harness.calibration.ambient import WINDOW, run_cases


def test_warmer_ambient_needs_less_current_as_parameter_and_as_input(fmu_dir):
    cold, warm, stepped = run_cases(fmu_dir, stop=WINDOW[1])
    for case in (cold, warm, stepped):  # the loop holds the strain in each case
        strain = case.result.loc[case.result["time"] >= WINDOW[0], "wire.strain"]
        assert abs(strain.mean() - 2.5) < 0.05
    assert warm.mean_current() < cold.mean_current() - 20.0
    assert stepped.mean_current() < cold.mean_current() - 20.0
