"""Issue 16, item 12: a broken SSP names the file and element at fault, in one line, and a
component source outside the package is refused as such."""

import re
import zipfile
from pathlib import Path

import pytest

from harness.cli.main import main

LOOP = "strain_pi_ki55"


@pytest.fixture
def unpacked(ssp_dir, tmp_path) -> Path:
    folder = tmp_path / "loop"
    with zipfile.ZipFile(ssp_dir / f"{LOOP}.ssp") as zf:
        zf.extractall(folder)
    return folder


def _edit(folder: Path, old: str, new: str) -> None:
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    assert old in text, old
    ssd.write_text(text.replace(old, new, 1))


def _zip(folder: Path, target: Path) -> Path:
    with zipfile.ZipFile(target, "w") as zf:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(folder))
    return target


def _error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc in (1, 2) and len(err) == 1, err
    return err[0]


def test_a_corrupt_fmu_in_an_ssp_is_named(unpacked, tmp_path, capsys):
    (unpacked / "resources" / "PI.fmu").write_bytes(b"not a zip at all")
    ssp = _zip(unpacked, tmp_path / "broken.ssp")
    line = _error(capsys, ["run", str(ssp), "--stop", "1"])
    assert "component controller" in line and "resources/PI.fmu" in line
    assert "is not an FMU (zip archive)" in line and str(ssp) in line


def test_an_fmu_with_a_damaged_member_is_named(unpacked, capsys):
    fmu = unpacked / "resources" / "PI.fmu"
    data = bytearray(fmu.read_bytes())
    with zipfile.ZipFile(fmu) as zf:
        info = zf.getinfo("modelDescription.xml")
    start = info.header_offset + 30 + len(info.filename) + 10
    data[start] ^= 0xFF  # one flipped byte inside the compressed model description
    fmu.write_bytes(bytes(data))
    line = _error(capsys, ["run", str(unpacked), "--stop", "1"])
    assert "component controller" in line and "resources/PI.fmu" in line


def test_a_source_outside_the_package_is_refused_as_such(unpacked, capsys):
    _edit(unpacked, 'source="resources/PI.fmu"', 'source="../../../../etc/passwd"')
    line = _error(capsys, ["run", str(unpacked), "--stop", "1"])
    assert "source '../../../../etc/passwd' lies outside the package" in line
    assert "component controller" in line


def test_a_duplicate_component_name_is_named(unpacked, capsys):
    _edit(unpacked, 'name="controller"', 'name="daq"')
    line = _error(capsys, ["run", str(unpacked), "--stop", "1"])
    assert re.search(r"SystemStructure\.ssd:\d+.*component name 'daq' is used twice", line)


def test_a_damaged_ssp_archive_is_named(ssp_dir, tmp_path, capsys):
    data = bytearray((ssp_dir / f"{LOOP}.ssp").read_bytes())
    with zipfile.ZipFile(ssp_dir / f"{LOOP}.ssp") as zf:
        info = zf.getinfo("SystemStructure.ssd")
    data[info.header_offset + 30 + len(info.filename) + 20] ^= 0xFF
    ssp = tmp_path / "damaged.ssp"
    ssp.write_bytes(bytes(data))
    line = _error(capsys, ["run", str(ssp), "--stop", "1"])
    assert str(ssp) in line
