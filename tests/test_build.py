"""The build pipeline: discovery, the generated entry module, reproducible model descriptions."""

import zipfile

import pytest
from fmpy import read_model_description

from harness.build import BuildError, build_all, discover


def test_every_model_folder_declares_its_fmus():
    sources = {s.identifier: s for s in discover()}
    assert "SmaWire" in sources
    assert sources["SmaWire"].folder == "sma_wire"
    assert sources["SmaWire"].package == "_smacosim_SmaWire"


def test_entry_module_subclasses_the_project_slave_and_balances_pythonfmu(wire_fmu):
    with zipfile.ZipFile(wire_fmu) as zf:
        entry = zf.read("resources/SmaWire.py").decode()
        assert zf.read("resources/slavemodule.txt").decode() == "SmaWire"
    assert "from _smacosim_SmaWire.sma_wire.slave import SmaWireSlave" in entry
    assert 'globals().setdefault("_instantiation_refs", []).append(globals())' in entry
    assert "class SmaWire(SmaWireSlave):" in entry


def test_identical_sources_give_the_same_guid(wire_fmu, tmp_path):
    again = build_all(tmp_path, only=["SmaWire"])[0]
    assert read_model_description(str(again)).guid == read_model_description(str(wire_fmu)).guid


def test_unknown_fmu_name_is_refused_listing_the_known_ones(tmp_path):
    with pytest.raises(BuildError, match=r"unknown FMU.*Nope.*known: .*SmaWire"):
        build_all(tmp_path, only=["Nope"])
