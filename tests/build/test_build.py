"""The build pipeline: discovery, the generated entry module, reproducible model descriptions."""

import json
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from harness.build.fmus import BuildError, build_all, discover


def test_every_model_folder_declares_its_fmus():
    sources = {s.identifier: s for s in discover()}
    assert "SmaWire" in sources
    assert sources["SmaWire"].folder == "sma_wire"
    assert sources["SmaWire"].package == "_smacosim_SmaWire"


def test_the_fmu_carries_our_binary_and_names_its_slave_class(wire_fmu):
    with zipfile.ZipFile(wire_fmu) as zf:
        names = set(zf.namelist())
        descriptor = json.loads(zf.read("resources/sma_cosim_fmu.json"))
    assert {n for n in names if n.startswith("binaries/")} == {"binaries/linux64/SmaWire.so"}
    assert "resources/SmaWire.py" not in names and "resources/slavemodule.txt" not in names
    assert descriptor == {
        "package": "_smacosim_SmaWire",
        "module": "sma_wire.slave",
        "class": "SmaWireSlave",
    }


def test_identical_sources_give_byte_identical_fmus(wire_fmu, tmp_path):
    again = build_all(tmp_path, only=["SmaWire"])[0]
    assert again.read_bytes() == wire_fmu.read_bytes()
    md = read_model_description(str(again))
    assert md.generationDateAndTime is None


def test_identical_sources_give_the_same_guid(wire_fmu, tmp_path):
    again = build_all(tmp_path, only=["SmaWire"])[0]
    assert read_model_description(str(again)).guid == read_model_description(str(wire_fmu)).guid


def test_unknown_fmu_name_is_refused_listing_the_known_ones(tmp_path):
    with pytest.raises(BuildError, match=r"unknown FMU.*Nope.*known: .*SmaWire"):
        build_all(tmp_path, only=["Nope"])


def test_a_loop_packed_again_after_its_files_are_touched_is_byte_identical(fmu_dir, tmp_path):
    # a rebuild rewrites every file (new modification times) with the same content: the
    # SSP must not change, or every sweep point hashed on it would run again
    import os
    import shutil

    from harness.ssp.catalogue import SSP_SOURCES, pack

    ssd = shutil.copy(SSP_SOURCES / "strain_pi_ki55.ssd", tmp_path / "strain_pi_ki55.ssd")
    fmus = shutil.copytree(fmu_dir, tmp_path / "fmus")
    first = pack(Path(ssd), fmus, tmp_path / "a").read_bytes()
    for path in [Path(ssd), *Path(fmus).iterdir()]:
        os.utime(path, (1_000_000_000, 1_000_000_000))
    assert pack(Path(ssd), fmus, tmp_path / "b").read_bytes() == first
