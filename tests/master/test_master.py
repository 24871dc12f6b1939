"""The fmpy master: ordering, parameter precedence, transformations, deterministic output,
and one-line errors for broken SSPs and bad overrides."""

import shutil
import zipfile
from pathlib import Path

import pytest

from harness.cli.main import main
from harness.master.algorithm import _conversion, derive_order, open_package, run
from harness.ssp.ssd import SspError


@pytest.fixture
def unpacked(ssp_dir, tmp_path) -> Path:
    """An editable unpacked copy of the strain PI loop."""
    folder = tmp_path / "loop"
    with zipfile.ZipFile(ssp_dir / "strain_pi_ki55.ssp") as zf:
        zf.extractall(folder)
    return folder


def _edit(folder: Path, old: str, new: str, count: int = 1) -> None:
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    assert old in text, old
    ssd.write_text(text.replace(old, new, count))


def test_order_follows_the_signal_and_breaks_the_loop_at_the_feedback(unpacked):
    package = open_package(unpacked)
    assert derive_order(package.system) == ["command", "controller", "load", "wire", "daq"]


def test_parameters_apply_in_ssp_order_then_ssv_then_set(unpacked, tmp_path):
    variant = tmp_path / "variant.ssv"
    shutil.copy(unpacked / "resources" / "load_210MPa.ssv", variant)
    result = run(
        unpacked, ssv_files=[variant], sets=["wire.mass=0.7", "controller.Ki=60"], stop=0.05
    )
    params = result.attrs["parameters"]
    assert params["controller"]["Kp"] == 300.0  # the SSD's own binding
    assert params["controller"]["Ki"] == 60.0  # --set beats the SSD
    assert params["wire"]["mass"] == 0.7  # --set beats the --ssv variant


def test_linear_transformation_of_a_connection_is_applied(unpacked):
    _edit(
        unpacked,
        'endElement="controller" endConnector="command"/>',
        'endElement="controller" endConnector="command">'
        '<ssc:LinearTransformation factor="2.0" offset="0.5"/></ssd:Connection>',
    )
    result = run(unpacked, stop=0.1)
    assert (result["controller.command"].iloc[1:] == 2.0 * 1.5 + 0.5).all()


def test_unit_conversion_between_connectors():
    assert _conversion("mA", "A", "x") == (0.001, 0.0)
    factor, offset = _conversion("degC", "degC", "x")
    assert (factor, offset) == (1.0, 0.0)
    with pytest.raises(SspError, match="cannot be connected"):
        _conversion("mA", "V", "here")


def test_same_command_twice_gives_byte_identical_csv(ssp_dir, tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for out in (a, b):
        assert (
            main(["run", str(ssp_dir / "power_pi_ki49.ssp"), "--stop", "5", "--out", str(out)]) == 0
        )
    assert a.read_bytes() == b.read_bytes()
    assert a.with_suffix(".json").read_bytes() == b.with_suffix(".json").read_bytes()


def _one_line_error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            'endElement="controller" endConnector="measurement"',
            'endElement="controler" endConnector="measurement"',
            "unknown component 'controler'",
        ),
        (
            'endElement="controller" endConnector="measurement"',
            'endElement="controller" endConnector="measurment"',
            "component controller has no connector 'measurment'",
        ),
        (
            'startElement="daq" startConnector="strain"',
            'startElement="controller" startConnector="command"',
            "starts at input command; a connection must start at an output",
        ),
        (
            '<ssd:Connector name="command" kind="input">\n            <ssc:Real unit="%"/>',
            '<ssd:Connector name="command" kind="input">\n            <ssc:Integer/>',
            "connector command is declared Integer but is Real in PI.fmu",
        ),
        ("</ssd:SystemStructureDescription>", "", "malformed XML"),
    ],
    ids=[
        "unknown component",
        "unknown connector",
        "input to input",
        "type mismatch",
        "malformed XML",
    ],
)
def test_broken_ssd_is_one_line_naming_element_and_reason(unpacked, capsys, old, new, expected):
    _edit(unpacked, old, new)
    line = _one_line_error(capsys, ["run", str(unpacked), "--stop", "0.1"])
    assert expected in line and str(unpacked) in line


def test_connection_between_different_types_is_refused(unpacked, capsys):
    _edit(
        unpacked,
        '<ssd:Connector name="current_command" kind="input">',
        '<ssd:Connector name="open_circuit" kind="input"><ssc:Boolean/></ssd:Connector>'
        '<ssd:Connector name="current_command" kind="input">',
    )
    _edit(
        unpacked,
        'endElement="load" endConnector="current_command"',
        'endElement="load" endConnector="open_circuit"',
    )
    line = _one_line_error(capsys, ["run", str(unpacked)])
    assert "type mismatch: Real to Boolean" in line


def test_missing_fmu_file_is_named(unpacked, capsys):
    (unpacked / "resources" / "PI.fmu").unlink()
    line = _one_line_error(capsys, ["run", str(unpacked)])
    assert "component controller" in line and "resources/PI.fmu not found" in line


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("controller.Kq=1", "controller has no parameter 'Kq'"),
        ("controller.Kp=abc", "'abc' is not a number"),
        ("contoller.Kp=1", "unknown component 'contoller'"),
        ("Kp=1", "expected component.variable=value"),
    ],
)
def test_bad_set_override_is_one_line(unpacked, capsys, override, expected):
    line = _one_line_error(capsys, ["run", str(unpacked), "--set", override])
    assert expected in line and override in line


def test_a_failing_fmu_parameter_names_component_and_parameter(unpacked, capsys):
    line = _one_line_error(capsys, ["run", str(unpacked), "--set", "wire.length=-1"])
    assert "component wire" in line and "parameter length = -1.0 mm" in line


def test_debug_shows_the_traceback(unpacked):
    with pytest.raises(Exception, match="contoller"):
        main(["--debug", "run", str(unpacked), "--set", "contoller.Kp=1"])


def test_a_failed_initialisation_leaves_no_extracted_fmu_behind(unpacked, tmp_path, monkeypatch):
    import tempfile

    from harness.master.algorithm import MasterError

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    with pytest.raises(MasterError, match=r"component wire: .*length = -1\.0 mm"):
        run(unpacked, sets=["wire.length=-1"], stop=0.1)
    assert list(scratch.iterdir()) == []


def test_a_refused_step_names_component_time_and_the_fmus_reason(unpacked):
    from harness.master.algorithm import MasterError

    # a wire so long that the supply cannot drive it: the DAQ's reading overflows
    with pytest.raises(MasterError) as err:
        run(unpacked, sets=["wire.length=1e308"], stop=1.0)
    message = str(err.value)
    assert message.startswith("component ") and "fmi2DoStep at t = " in message
    assert "returned fmi2Discard: " in message and "refused, state unchanged" in message


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_initialisation_gives_each_connected_input_its_sources_initial_output(
    loop_results, algorithm
):
    # as libcosim, ecos and the FMU containers initialise: the command map's output at
    # t = 0 is already the map of the initial command (1.5 %), not of the input's start
    # value, so the static map's output does not move when the first step leaves it alone
    result = loop_results("strain_via_power", algorithm=algorithm)
    first, second = result.iloc[0], result.iloc[1]
    assert first["map.input"] == first["command.command"] == second["command.command"] == 1.5
    assert first["map.output"] == second["map.output"] != 0.0


def test_an_fmu_is_described_once_per_file_version(fmu_dir, tmp_path):
    import os

    from harness.master.fmi_host import model_description

    fmu = tmp_path / "x.fmu"
    shutil.copy(fmu_dir / "SmaWire.fmu", fmu)
    first = model_description(fmu)
    assert model_description(fmu) is first  # the master's check and the instance share it
    shutil.copy(fmu_dir / "CommandMap.fmu", tmp_path / "new.fmu")
    os.replace(tmp_path / "new.fmu", fmu)
    assert first.modelName == "SmaWire"
    assert model_description(fmu).modelName == "CommandMap"
