"""Regression references of the Table 9 loops under the hypothesis bench, beside the
catalogue's own (tests/references/, default parameters), in the same format
(harness/reference.py) under tests/references/bench_hypothesis/.

    python3 -m harness.calibration.references create|check

`sma-cosim reference` runs loops with their shipped parameters; these references are runs
with `bench_hypothesis.ssv` (and its PI companion, harness/calibration/sets.py) applied and
250 s long (acceptance.STOP), so they pin what the
calibration docs and acceptance counts rest on.
"""

import argparse
import sys
from pathlib import Path

from harness.calibration.acceptance import PI_LOOPS, STOP
from harness.calibration.sets import SETS, hypothesis_files
from harness.references import regression as reference

FOLDER = Path(__file__).resolve().parents[2] / "tests" / "references" / SETS["hypothesis"].stem


def run_loops(ssp_of, loops=PI_LOOPS, files_of=hypothesis_files, stop: float = STOP) -> dict:
    """loop -> the recorded table of one run with `files_of(loop)` (SSV files) applied."""
    from harness.master.algorithm import run

    return {
        loop: run(ssp_of(loop), ssv_files=[str(f) for f in files_of(loop)], stop=stop)
        for loop in loops
    }


def create(results: dict, folder: Path = FOLDER) -> list[Path]:
    return [reference.create(result, folder, name=loop) for loop, result in results.items()]


def failures(results: dict, folder: Path = FOLDER) -> list[str]:
    """One line per signal of a run outside its reference's band (empty: all pass)."""
    lines = []
    for loop, result in results.items():
        ref = reference.load(folder, loop)
        options = reference.run_options(ref)
        if options["stop"] != result.attrs["stop"]:
            lines.append(f"{loop}: run to {result.attrs['stop']} s, reference {options['stop']} s")
            continue
        lines += [f"{loop}: {v.line()}" for v in reference.compare(ref, result) if not v.passed]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m harness.calibration.references")
    parser.add_argument("action", choices=("create", "check"))
    args = parser.parse_args(argv)
    from harness.ssp.workspace import ssp_path

    results = run_loops(ssp_path)
    if args.action == "create":
        for path in create(results):
            print(f"wrote {path}")
        return 0
    bad = failures(results)
    print("\n".join(bad) if bad else f"{len(results)} loops match {FOLDER}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
