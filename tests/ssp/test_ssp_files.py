"""The catalogue's SSP files: generated from harness/ssp/catalogue.py, schema-valid, packed
self-contained, and each runs to its stop time with the master."""

import zipfile

import pytest
from lxml import etree

from harness.ssp import ssv
from harness.ssp.catalogue import LOOPS, PARAMETERS, SSP_SOURCES, fmus_of
from harness.ssp.ssd import parse, to_xml

SCHEMA = ssv.SCHEMA_DIR / "SystemStructureDescription.xsd"


@pytest.mark.parametrize("name", list(LOOPS))
def test_committed_ssd_is_the_catalogue_code(name):
    assert (SSP_SOURCES / f"{name}.ssd").read_bytes() == to_xml(LOOPS[name].build()), (
        "ssp/ is stale: run `sma-cosim write-ssp`"
    )


@pytest.mark.parametrize("name", list(LOOPS))
def test_packed_ssp_is_schema_valid_and_self_contained(ssp_dir, name):
    schema = etree.XMLSchema(etree.parse(str(SCHEMA)))
    with zipfile.ZipFile(ssp_dir / f"{name}.ssp") as zf:
        ssd = zf.read("SystemStructure.ssd")
        assert schema.validate(etree.fromstring(ssd)), schema.error_log.last_error
        system = parse(ssd, name)
        names = set(zf.namelist())
        for fmu in fmus_of(system):
            assert f"resources/{fmu}.fmu" in names
        for path in PARAMETERS.glob("*.ssv"):
            assert f"resources/{path.name}" in names


def test_every_parameter_set_is_schema_valid():
    for path in PARAMETERS.glob("*.ssv"):
        ssv.validate(path)


@pytest.mark.parametrize("name", list(LOOPS))
def test_every_loop_runs_to_its_stop_time(loop_results, name):
    result = loop_results(name)
    assert result["time"].iloc[-1] == pytest.approx(result.attrs["stop"])
    assert result.notna().all().all()


@pytest.mark.parametrize("name", list(LOOPS))
def test_every_parameter_set_of_an_ssd_bears_the_systems_name(name):
    # ecos applies one named set across all components, and only the one init() names
    root = etree.parse(str(SSP_SOURCES / f"{name}.ssd")).getroot()
    sets = root.findall(
        ".//{http://ssp-standard.org/SSP1/SystemStructureParameterValues}ParameterSet"
    )
    assert sets, name
    assert {s.get("name") for s in sets} == {name}


@pytest.mark.parametrize("name", list(LOOPS))
def test_every_input_connector_of_an_ssd_is_driven_by_a_connection(name):
    # fmpy's simulate_ssp wires an undriven input connector to the previous input's source
    system = parse((SSP_SOURCES / f"{name}.ssd").read_bytes(), name)
    driven = {(c.end_element, c.end_connector) for c in system.connections}
    undriven = [
        f"{comp.name}.{c.name}"
        for comp in system.components
        for c in comp.connectors
        if c.kind == "input" and (comp.name, c.name) not in driven
    ]
    assert not undriven
