"""Every FMU the build produces: fmpy validation, fmpy CLI with the default experiment,
declared units and structure, self-contained run-time code."""

import ast
import subprocess
import sys
import zipfile

import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from harness.build.fmus import discover

IDENTIFIERS = [src.identifier for src in discover()]


@pytest.fixture(params=IDENTIFIERS)
def fmu(request, fmu_dir):
    return fmu_dir / f"{request.param}.fmu"


def test_fmu_passes_fmpy_validation(fmu):
    assert validate_fmu(str(fmu)) == []


def test_model_description_declares_units_descriptions_and_structure(fmu):
    md = read_model_description(str(fmu))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            # loop-dependent quantities (a command in %, Ohm/m or W/m) say so instead
            assert v.unit in units or "unit of the" in v.description, v.name
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert float(md.defaultExperiment.stepSize) == 0.01


def test_fmpy_cli_info_and_simulate_work_with_the_default_experiment(fmu, tmp_path):
    info = subprocess.run(
        [sys.executable, "-m", "fmpy.cli", "info", str(fmu)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert fmu.stem in info.stdout
    out = tmp_path / "out.csv"
    done = subprocess.run(
        [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu), "--output-file", str(out)],
        capture_output=True,
        text=True,
    )
    # strict: a crash at exit after the results were written would show here
    assert done.returncode == 0, done.stderr
    md = read_model_description(str(fmu))
    lines = out.read_text().splitlines()
    # fmpy records at most ~500 points: the interval is a multiple of the step size
    assert float(lines[-1].split(",")[0]) == pytest.approx(float(md.defaultExperiment.stopTime))
    assert len(lines) > 100
    result = simulate_fmu(str(fmu))
    assert result["time"][-1] == pytest.approx(float(md.defaultExperiment.stopTime))


def test_bundled_sources_use_only_the_standard_library_and_their_own_package(fmu):
    allowed = set(sys.stdlib_module_names) | {"pythonfmu", f"_smacosim_{fmu.stem}"}
    with zipfile.ZipFile(fmu) as zf:
        sources = [n for n in zf.namelist() if n.endswith(".py") and "/pythonfmu/" not in n]
        assert f"resources/_smacosim_{fmu.stem}/_runtime/slave.py" in sources
        for name in sources:
            for node in ast.walk(ast.parse(zf.read(name))):
                if isinstance(node, ast.Import):
                    roots = [a.name.split(".")[0] for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    roots = [node.module.split(".")[0]]
                else:
                    continue
                assert set(roots) <= allowed, f"{name} imports {roots}"
