"""Run a system built in memory (not in the catalogue): packed into a temporary SSP folder
with the FMUs it names, then run by the master."""

import shutil
import tempfile
from pathlib import Path

from harness.master.algorithm import run
from harness.ssp.catalogue import fmus_of
from harness.ssp.ssd import System, to_xml


def run_system(system: System, fmu_dir: Path, **options):
    """Run a system built in memory (not in the catalogue) with the FMUs of `fmu_dir`: an
    unpacked SSP in a temporary folder, removed afterwards; `options` go to master.run."""
    with tempfile.TemporaryDirectory(prefix=f"sma_cosim_{system.name}_") as tmp:
        folder = Path(tmp)
        (folder / "resources").mkdir()
        for fmu in fmus_of(system):
            shutil.copy(Path(fmu_dir) / f"{fmu}.fmu", folder / "resources" / f"{fmu}.fmu")
        (folder / "SystemStructure.ssd").write_bytes(to_xml(system))
        return run(folder, **options)
