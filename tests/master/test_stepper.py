"""The master's C stepping loop (harness/master/stepper.c) is the Python loop made faster,
nothing else: the same tables bit for bit, the same failures and progress reports, and
without a C compiler the master still runs, in Python."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.build import binary
from harness.master import algorithm, stepper
from harness.master.algorithm import MasterError, run

CASES = [  # a closed loop, a NARMA-L2 loop, the two-wire actuator, an open loop
    ("strain_pi_ki55", 30.0),
    ("power_narma", 20.0),
    ("actuator_strain_pi", 20.0),
    ("characterisation", 30.0),
]


def _in_both_loops(monkeypatch, function):
    """(function() with stepper.c, function() with the master's Python loop)."""
    fast = function()
    with monkeypatch.context() as m:
        m.setattr(stepper, "kernel", lambda: None)
        return fast, function()


def _run_both(monkeypatch, *args, **kwargs):
    return _in_both_loops(monkeypatch, lambda: run(*args, **kwargs))


def test_this_machine_runs_the_c_loop(ssp_dir):
    assert stepper.kernel() is not None, "stepper.c did not compile here"
    assert run(ssp_dir / "strain_pi_ki55.ssp", stop=0.1).attrs["stepper"] == "C"


@pytest.mark.parametrize("algorithm_name", algorithm.ALGORITHMS)
@pytest.mark.parametrize(("name", "stop"), CASES)
def test_the_c_and_python_loops_give_bit_identical_tables(
    ssp_dir, monkeypatch, name, stop, algorithm_name
):
    fast, slow = _run_both(
        monkeypatch, ssp_dir / f"{name}.ssp", algorithm=algorithm_name, stop=stop
    )
    assert (fast.attrs["stepper"], slow.attrs["stepper"]) == ("C", "Python")
    assert list(fast.columns) == list(slow.columns)
    assert np.array_equal(fast.to_numpy(), slow.to_numpy())


def test_a_linear_transformation_is_applied_alike(ssp_dir, monkeypatch, tmp_path):
    # a connection with factor and offset (the master applies value_end = f x + o)
    import zipfile

    folder = tmp_path / "loop"
    with zipfile.ZipFile(ssp_dir / "strain_pi_ki55.ssp") as zf:
        zf.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    end = 'endElement="controller" endConnector="measurement"'
    assert f"{end}/>" in text
    text = text.replace(
        f"{end}/>",
        f'{end}><ssc:LinearTransformation factor="0.93" offset="0.011"/></ssd:Connection>',
    )
    ssd.write_text(text)
    fast, slow = _run_both(monkeypatch, folder, stop=20.0)
    assert np.array_equal(fast.to_numpy(), slow.to_numpy())
    column = fast.columns.get_loc("controller.measurement")
    assert fast.iloc[-1, column] == 0.93 * fast["daq.strain"].iloc[-2] + 0.011


@pytest.mark.parametrize("algorithm_name", algorithm.ALGORITHMS)
def test_a_refused_step_fails_with_the_same_message_in_both_loops(
    ssp_dir, monkeypatch, algorithm_name
):
    def failure():
        with pytest.raises(MasterError) as err:
            run(
                ssp_dir / "strain_pi_ki55.ssp",
                sets=["wire.length=1e308"],
                algorithm=algorithm_name,
                stop=1.0,
            )
        return str(err.value)

    fast, slow = _in_both_loops(monkeypatch, failure)
    assert fast == slow
    assert "fmi2DoStep at t = " in fast and "returned fmi2Discard" in fast


def test_progress_is_reported_after_the_same_steps(ssp_dir, monkeypatch):
    def reports():
        seen = []
        run(ssp_dir / "strain_pi_ki55.ssp", stop=30.01, progress=lambda k, n: seen.append((k, n)))
        return seen

    fast, slow = _in_both_loops(monkeypatch, reports)
    assert fast == slow
    assert fast == [(1, 3001), (1001, 3001), (2001, 3001), (3001, 3001)]


def test_without_a_c_compiler_the_master_steps_in_python(ssp_dir, monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))

    def no_compiler():
        raise binary.BinaryError("no C compiler")

    monkeypatch.setattr(binary, "compiler", no_compiler)
    assert stepper._load() is None
    monkeypatch.setattr(stepper, "kernel", stepper._load)
    assert run(ssp_dir / "strain_pi_ki55.ssp", stop=1.0).attrs["stepper"] == "Python"


def _load_in_a_process(cache: Path) -> None:
    # a process of its own: dlopen reuses a library already loaded under the same path
    code = "from harness.master import stepper; assert stepper._load() is not None"
    env = {**os.environ, "XDG_CACHE_HOME": str(cache)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_the_loop_is_compiled_once_into_the_cache_and_a_broken_copy_is_rebuilt(tmp_path):
    _load_in_a_process(tmp_path)
    (built,) = (tmp_path / "sma-cosim").glob("stepper-*.so")
    assert [p.name for p in built.parent.iterdir()] == [built.name]  # no temporary left
    whole = built.read_bytes()
    _load_in_a_process(tmp_path)
    assert built.read_bytes() == whole  # loaded from the cache, not rebuilt
    built.write_bytes(whole[:100])  # truncated, as by a full disk
    _load_in_a_process(tmp_path)
    assert built.read_bytes() == whole
