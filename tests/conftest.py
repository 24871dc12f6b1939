"""Shared fixtures: the FMUs are built once per test session from the working tree."""

from pathlib import Path

import pytest

from harness.build import build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def wire_fmu(fmu_dir) -> Path:
    return fmu_dir / "SmaWire.fmu"
