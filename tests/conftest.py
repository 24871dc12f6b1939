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


@pytest.fixture(scope="session")
def ssp_dir(fmu_dir, tmp_path_factory) -> Path:
    """Every catalogue loop packed as .ssp from the committed SSDs and fresh FMUs."""
    from harness.catalogue import pack_all

    out = tmp_path_factory.mktemp("ssp")
    pack_all(fmu_dir, out)
    return out


@pytest.fixture(scope="session")
def loop_results(ssp_dir):
    """Run each catalogue loop once per session (Gauss-Seidel), memoised by name."""
    from harness.master import run

    cache: dict[tuple, object] = {}

    def get(name: str, *ssv_files: str, algorithm: str | None = None):
        key = (name, ssv_files, algorithm)
        if key not in cache:
            cache[key] = run(ssp_dir / f"{name}.ssp", ssv_files=ssv_files, algorithm=algorithm)
        return cache[key]

    return get


@pytest.fixture(scope="session")
def quick_report(fmu_dir, ssp_dir, tmp_path_factory) -> Path:
    """`sma-cosim report --quick` built once per session (test_report, test_report_browser)."""
    from harness.cli import main

    out = tmp_path_factory.mktemp("report")
    args = ["report", "--quick", "--out", str(out), "--ssp", str(ssp_dir), "--fmus", str(fmu_dir)]
    assert main(args) == 0
    return out
