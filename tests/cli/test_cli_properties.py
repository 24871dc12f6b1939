"""Issue 16: whatever a careless or hostile user does to a catalogue SSP and to the `run`
arguments, the CLI either succeeds with a complete CSV + JSON pair, or fails with exit 1/2
and one line naming the culprit: no traceback, no partial file, no run beyond its bound.

Each example mutates an unpacked copy of the strain PI loop (one of: nothing, a parameter
value, a connector or component name, a component source, the stop time, the XML itself)
and draws the run's --stop/--step/--set/--out/--plot from values that are fine, wrong in
type, out of range, beyond 32 bits or beyond the master's bounds. The run happens in this
process (fast), under an alarm that fails the example if it outlasts BOUND_S.
"""

import json
import re
import shutil
import signal
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from harness.cli.main import main
from harness.master.results import read_csv

LOOP = "strain_pi_ki55"
BOUND_S = 60  # no example may run longer (the longest valid one simulates 5 s)

SSD_MUTATIONS = {
    "none": ("", ""),
    "Kp text": ('<ssv:Real value="300.0"/>', '<ssv:Real value="fast"/>'),
    "Kp nan": ('<ssv:Real value="300.0"/>', '<ssv:Real value="NaN"/>'),
    "Kp huge": ('<ssv:Real value="300.0"/>', '<ssv:Real value="1e308"/>'),
    "mass negative": ('name="mass">\n                    <ssv:Real value="0.45"/>', None),
    "connector renamed": ('startConnector="strain" endElement="controller"', None),
    "component renamed": ('endElement="controller" endConnector="command"', None),
    "duplicate name": ('name="controller"', 'name="daq"'),
    "source outside": ('source="resources/PI.fmu"', 'source="../../../etc/passwd"'),
    "source missing": ('source="resources/PI.fmu"', 'source="resources/Nope.fmu"'),
    "stop zero": ('stopTime="200.0"', 'stopTime="0.0"'),
    "stop negative": ('stopTime="200.0"', 'stopTime="-5"'),
    "truncated XML": ("</ssd:SystemStructureDescription>", ""),
    "Integer where Real": ('<ssv:Real value="55.0"/>', '<ssv:Integer value="40"/>'),
}
_REPLACEMENTS = {
    "mass negative": 'name="mass">\n                    <ssv:Real value="-1"/>',
    "connector renamed": 'startConnector="strian" endElement="controller"',
    "component renamed": 'endElement="contoller" endConnector="command"',
}

# Valid values, then wrong ones with what the one-line error must name (None: the run may
# fail later, inside an FMU, and the FMU's message is the lead's item 11, not checked here).
VALID = {
    "stop": ["1", "2.5", "5"],
    "step": [None, "0.01", "0.05"],
    "set": [(), ("controller.Kp=250",), ("daq.seed=7", "controller.Ki=40")],
    "out": ["r.csv", "sub/r.csv"],
    "plot": [None, "p.png", "p.svg"],
}
WRONG = {
    "stop": {
        "0": "stop",
        "-1": "stop",
        "1e-9": "no step",
        "nan": "stop",
        "inf": "stop",
        "1e9": "at most",
        "abc": "--stop",
        "1.0005": "whole number",
    },
    "step": {"0": "step", "-0.01": "step", "1e-300": "steps", "nan": "step", "x": "--step"},
    "set": {
        "daq.seed=4294967301": "32-bit",
        "daq.seed=-1": "seed",
        "wire.n_parallel=4294967297": "32-bit",
        "wire.length=-1": "length",
        "wire.length=1e308": None,
        "daq.sample_rate=1e12": "sample_rate",
        "controller.sample_time=1e-12": "sample_time",
        "controller.nosuch=1": "nosuch",
        "nosuch.Kp=1": "nosuch",
        "controller.Kp=abc": "abc",
        "Kp=1": "Kp=1",
        "controller.Kp": "controller.Kp",
    },
    "out": {"r.json": "--out", "r": "--out", "dir.csv": "dir.csv", "file.txt/r.csv": "file.txt"},
    "plot": {"p.bmp": "--plot", "dir.csv": "--plot", "file.txt/p.png": "file.txt"},
}
# SSD mutations that must fail, with what the error must name
SSD_CULPRITS = {
    "Kp text": "fast",
    "connector renamed": "strian",
    "component renamed": "contoller",
    "duplicate name": "used twice",
    "source outside": "outside the package",
    "source missing": "Nope.fmu",
    "truncated XML": "malformed XML",
    "mass negative": "mass",
}


@pytest.fixture(scope="module")
def pristine(ssp_dir, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("pristine") / "loop"
    with zipfile.ZipFile(ssp_dir / f"{LOOP}.ssp") as zf:
        zf.extractall(folder)
    return folder


class _Overrun(BaseException):
    """Raised by the alarm: a BaseException, so the CLI's error handler cannot absorb it."""


def _alarm(signum, frame):
    raise _Overrun


def _mutate(pristine: Path, work: Path, mutation: str) -> Path:
    loop = work / "loop"
    shutil.copytree(pristine, loop)
    old, new = SSD_MUTATIONS[mutation]
    if old:
        ssd = loop / "SystemStructure.ssd"
        text = ssd.read_text()
        assert old in text, mutation
        ssd.write_text(text.replace(old, new if new is not None else _REPLACEMENTS[mutation], 1))
    return loop


@st.composite
def runs(draw):
    """One run's SSD mutation and arguments, with at most one culprit (`broken`)."""
    broken = draw(st.sampled_from(["none", "ssd", *VALID]))
    mutation = draw(st.sampled_from(list(SSD_MUTATIONS))) if broken == "ssd" else "none"
    values, expected = {}, None
    for field, valid in VALID.items():
        if field == broken:
            value = draw(st.sampled_from(list(WRONG[field])))
            expected = WRONG[field][value]
            values[field] = (value,) if field == "set" else value
        else:
            values[field] = draw(st.sampled_from(valid))
    if broken == "ssd":
        expected = SSD_CULPRITS.get(mutation)
    return broken, mutation, values, expected


@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(run=runs())
def test_any_run_gives_a_whole_result_or_one_line_naming_the_culprit(
    pristine, tmp_path_factory, capsys, run
):
    broken, mutation, values, expected = run
    work = tmp_path_factory.mktemp("example")
    loop = _mutate(pristine, work, mutation)
    results = work / "results"
    results.mkdir()
    (results / "dir.csv").mkdir()
    (results / "file.txt").write_text("a file, not a folder")
    before = sorted(p.relative_to(results) for p in results.rglob("*"))
    argv = ["run", str(loop), "--stop", values["stop"], "--out", str(results / values["out"])]
    argv += ["--step", values["step"]] if values["step"] is not None else []
    argv += [a for s in values["set"] for a in ("--set", s)]
    argv += ["--plot", str(results / values["plot"])] if values["plot"] is not None else []

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(BOUND_S)
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        rc = exc.code
    except _Overrun:
        pytest.fail(f"ran longer than {BOUND_S} s: {argv}")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    captured = capsys.readouterr()
    event(f"culprit {broken}: exit {rc}")
    err = [line for line in captured.err.splitlines() if not line.startswith("[WARNING]")]
    assert "Traceback" not in captured.err and "Traceback" not in captured.out
    leftovers = [p.name for p in results.rglob(".*")]
    assert leftovers == [], f"temporary files left: {leftovers}"
    if rc == 0:
        assert broken in ("none", "ssd") and mutation not in SSD_CULPRITS, argv
        csv = results / values["out"]
        frame = read_csv(csv)  # the pair is whole: the JSON's digest matches the CSV
        meta = json.loads(csv.with_suffix(".json").read_text())
        steps = round((meta["stop"] - meta["start"]) / meta["step"])
        assert len(frame) == steps + 1 and frame["time"].iloc[-1] == pytest.approx(meta["stop"])
        assert values["plot"] is None or (results / values["plot"]).stat().st_size > 0
    else:
        assert broken != "none", (rc, argv, err)
        assert rc in (1, 2), (rc, argv, err)
        assert len(err) == 1, err
        assert re.match(r"sma-cosim( run)?: error: \S", err[0]), err
        assert expected is None or expected in err[0], (expected, err[0])
        after = sorted(p.relative_to(results) for p in results.rglob("*"))
        assert after == before, f"a failed run wrote {set(after) - set(before)}"
