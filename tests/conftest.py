"""Shared fixtures: the FMUs are built once per test session from the working tree."""

import subprocess
from pathlib import Path

import pytest
from hypothesis import settings

from harness.build.fmus import build_all

# The suite is deterministic: property tests draw the same examples on every run (a failure
# found once is found again), and keep no example database in the working tree.
settings.register_profile("deterministic", derandomize=True, database=None)
settings.load_profile("deterministic")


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
    from harness.ssp.catalogue import pack_all

    out = tmp_path_factory.mktemp("ssp")
    pack_all(fmu_dir, out)
    return out


@pytest.fixture(scope="session")
def loop_results(ssp_dir):
    """Run each catalogue loop once per session (Gauss-Seidel), memoised by name."""
    from harness.master.algorithm import run

    cache: dict[tuple, object] = {}

    def get(name: str, *ssv_files: str, algorithm: str | None = None):
        key = (name, ssv_files, algorithm)
        if key not in cache:
            cache[key] = run(ssp_dir / f"{name}.ssp", ssv_files=ssv_files, algorithm=algorithm)
        return cache[key]

    return get


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    """tests/c_host/fmi2_host.c compiled: a plain C FMI host with no Python linked."""
    from harness.build import binary as fmu_binary

    out = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    source = Path(__file__).parent / "c_host" / "fmi2_host.c"
    subprocess.run(
        [
            *(fmu_binary.compiler(), "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror"),
            *(f"-I{fmu_binary.FMI_HEADERS}", "-o", str(out), str(source), "-ldl"),
        ],
        check=True,
    )
    needed = subprocess.run(["ldd", str(out)], capture_output=True, text=True).stdout
    assert "python" not in needed.lower(), needed
    return out


@pytest.fixture(scope="session")
def quick_report(fmu_dir, ssp_dir, tmp_path_factory) -> Path:
    """`sma-cosim report --quick` built once per session (test_report, test_report_browser)."""
    from harness.cli.main import main

    out = tmp_path_factory.mktemp("report")
    args = ["report", "--quick", "--out", str(out), "--ssp", str(ssp_dir), "--fmus", str(fmu_dir)]
    assert main(args) == 0
    return out
