"""Regression references: every catalogue loop has one and today's FMUs reproduce it; a 1 %
change of a plant constant fails and names the signals that moved; a step delayed by one
sample passes, by two it does not.

The committed references (tests/references/) are regenerated, after a deliberate change of
model outputs, with `sma-cosim reference create --all --out tests/references`.
"""

import json
import re
import zipfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.cli.main import main
from harness.references import regression as reference
from harness.ssp.catalogue import LOOPS
from harness.ssp.ssd import Connector, read, to_xml

REFS = Path(__file__).resolve().parents[1] / "references"
LOOP = "strain_pi_ki55"


@pytest.mark.parametrize("name", list(LOOPS))
def test_every_catalogue_loop_reproduces_its_committed_reference(loop_results, name):
    ref = reference.load(REFS, name)  # a new loop without a reference fails here
    result = loop_results(name)
    assert reference.run_options(ref) == {
        "algorithm": result.attrs["algorithm"],
        "step": result.attrs["step"],
        "stop": result.attrs["stop"],
    }
    failed = [v.line() for v in reference.compare(ref, result) if not v.passed]
    assert not failed, "\n".join(failed)


def _shifted(result, samples: int):
    moved = result.copy()
    signals = [c for c in result.columns if c != "time"]
    moved[signals] = moved[signals].shift(samples).bfill()
    return moved


def test_a_one_sample_delay_passes_and_a_two_sample_delay_fails(loop_results, tmp_path):
    result = loop_results(LOOP)
    reference.create(result, tmp_path)
    ref = reference.load(tmp_path, LOOP)
    assert all(v.passed for v in reference.compare(ref, _shifted(result, 1)))
    late = {v.signal for v in reference.compare(ref, _shifted(result, 2)) if not v.passed}
    assert "command.command" in late  # its steps fall on stored samples (t = 50, 100, 150 s)


def _plant_changed_copy(ssp: Path, folder: Path, name: str, factor: float) -> Path:
    """An unpacked copy of the SSP whose wire binds `name` = factor x its default."""
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    system = read(ssd)
    wire = system.component("wire")
    wire.connectors.append(Connector(name, "parameter", "Real"))
    wire.parameters[name] = WIRE[name] * factor
    ssd.write_bytes(to_xml(system))
    return folder


def test_a_one_percent_change_of_a_plant_constant_fails_and_names_the_moved_signals(
    ssp_dir, loop_results, tmp_path, capsys, monkeypatch
):
    from harness.references import regression

    labels = []  # the failure plots' y axes, as drawn

    def recording(fig, png, **kw):
        labels.append([ax.get_ylabel() for ax in fig.axes])
        return save(fig, png, **kw)

    save = regression.save_figure
    monkeypatch.setattr(regression, "save_figure", recording)
    refs = tmp_path / "refs"  # of today's unchanged tree, so only the change can move a signal
    reference.create(loop_results(LOOP), refs)
    changed = _plant_changed_copy(ssp_dir / f"{LOOP}.ssp", tmp_path / "ssp", "R_A", 1.01)
    plots = tmp_path / "plots"
    code = main(["reference", "check", str(changed), "--refs", str(refs), "--plots", str(plots)])
    out = capsys.readouterr().out
    assert code == 1
    verdicts = dict(re.findall(r"^\s+(\S+)\s+(pass|FAIL)\b", out, re.MULTILINE))
    assert verdicts["wire.resistance"] == verdicts["wire.voltage"] == "FAIL"  # R and V = I R L
    assert verdicts["command.command"] == verdicts["wire.strain"] == "pass"
    assert f"wire.R_A: (unset) -> {WIRE['R_A'] * 1.01}" in out
    assert (plots / f"{LOOP}_wire_resistance.png").stat().st_size > 10_000
    assert ["wire.resistance (Ohm/m)", "reference - run (Ohm/m)"] in labels
    assert "reference check: 0 of 1 loop(s) pass" in out


def test_create_then_check_on_the_command_line_passes(ssp_dir, tmp_path, capsys):
    bode = str(ssp_dir / "bode.ssp")
    assert main(["reference", "create", bode, "--out", str(tmp_path)]) == 0
    assert main(["reference", "check", bode, "--refs", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'bode_ref.csv'}" in out
    assert "reference check: 1 of 1 loop(s) pass" in out


def test_a_missing_reference_fails_with_the_command_that_creates_it(ssp_dir, tmp_path, capsys):
    assert main(["reference", "check", str(ssp_dir / "bode.ssp"), "--refs", str(tmp_path)]) == 1
    assert "sma-cosim reference create bode --out" in capsys.readouterr().out


def test_the_files_follow_the_cross_check_layout(loop_results, tmp_path):
    result = loop_results("bode")
    csv = reference.create(result, tmp_path, tolerances={"wire.strain": (0.01, 0.0)})
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "wire.strain" in header and "load.current" in header
    opt = dict(line.split(",") for line in (tmp_path / "bode_ref.opt").read_text().splitlines())
    assert float(opt["StopTime"]) == result.attrs["stop"]
    assert float(opt["StepSize"]) == result.attrs["step"]
    ref = reference.load(tmp_path, "bode")
    assert ref.info["parameters"] == result.attrs["parameters"]
    assert ref.info["versions"]["fmpy"] == result.attrs["versions"]["fmpy"]
    assert ref.info["signals"]["wire.strain"] == {"atol": 0.01, "rtol": 0.0}
    assert len(ref.table) <= reference.MAX_ROWS + 1


@given(st.integers(1, 10**7))
def test_the_stored_rate_is_the_finest_that_keeps_the_file_short(n_steps):
    stride = reference.stride_for(n_steps)
    assert n_steps // stride <= reference.MAX_ROWS
    finer = [s for s in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10**4) if s < stride]
    assert all(n_steps // s > reference.MAX_ROWS for s in finer)


def test_bad_arguments_are_one_line_errors(capsys):
    assert main(["reference", "check"]) == 2
    assert "name at least one SSP" in capsys.readouterr().err
    assert main(["reference", "check", "no_such_loop"]) == 2
    assert "no_such_loop: no such SSP file, folder or catalogue loop" in capsys.readouterr().err


def _copy_reference(folder: Path, name: str = LOOP) -> tuple[Path, Path]:
    """A committed reference as written before sidecars carried the CSV's digest and row
    count, which the loader still reads: damage to the CSV then reaches the checks of its
    content (with the digest, any change of its bytes is refused before them)."""
    csv, sidecar, _ = reference.paths(folder, name)
    folder.mkdir(parents=True, exist_ok=True)
    csv.write_bytes(reference.paths(REFS, name)[0].read_bytes())
    info = json.loads(reference.paths(REFS, name)[1].read_text())
    info.pop("data_sha256", None)
    info.pop("rows", None)
    sidecar.write_text(json.dumps(info, indent=1))
    return csv, sidecar


def test_a_truncated_reference_is_refused_not_passed(ssp_dir, tmp_path, capsys):
    """Issue 16, item 4: 300 of 1002 lines passed a run the whole reference fails."""
    csv, _ = _copy_reference(tmp_path)
    csv.write_text("".join(csv.read_text().splitlines(keepends=True)[:300]))
    loop = str(ssp_dir / f"{LOOP}.ssp")
    profile = "command.profile=0:1.5; 50:2.5; 100:1.0; 150:0.5"
    assert main(["reference", "check", loop, "--refs", str(tmp_path), "--set", profile]) == 1
    assert "299 rows, but the run it records (0-200 s every 0.2 s) has 1001" in (
        capsys.readouterr().out
    )


@pytest.mark.parametrize(
    ("damage", "culprit"),
    [
        (lambda csv, js: js.write_text("{"), "_ref.json: not a JSON file"),
        (lambda csv, js: js.write_text("[]"), "_ref.json: not a 'sma-cosim reference 1' file"),
        (lambda csv, js: js.write_bytes(b"\xff\xfe"), "_ref.json: not a JSON file"),
        (lambda csv, js: csv.write_text(""), "_ref.csv: not a CSV table"),
        (lambda csv, js: csv.write_text("time\n"), "_ref.csv: expected columns time"),
        (lambda csv, js: csv.write_bytes(b"\xff\x00\x01"), "_ref.csv: not a CSV table"),
        (
            lambda csv, js: csv.write_text(csv.read_text().replace("\n1,", "\nx,", 1)),
            "holds values that are not numbers",
        ),
        (
            lambda csv, js: js.write_text(js.read_text().replace('"step": 0.01', '"step": "a"')),
            "step = 'a' is not a number",
        ),
    ],
)
def test_a_broken_reference_file_is_named_in_one_line(tmp_path, damage, culprit):
    """Issue 16, item 12: not `index 0 is out of bounds`."""
    csv, sidecar = _copy_reference(tmp_path)
    damage(csv, sidecar)
    with pytest.raises(reference.ReferenceError, match=re.escape(culprit)):
        reference.load(tmp_path, LOOP)


def test_a_new_reference_carries_its_csv_digest_and_a_mixed_pair_is_refused(loop_results, tmp_path):
    csv = reference.create(loop_results("bode"), tmp_path)
    assert reference.load(tmp_path, "bode").info["rows"] == 1001
    csv.write_text(csv.read_text().replace("e", "E"))  # same rows, other bytes
    with pytest.raises(reference.ReferenceError, match=r"do not match bode_ref\.json"):
        reference.load(tmp_path, "bode")
