"""The tables the pages show that are generated from the code, and where they live.

`python3 tests/docs/generated_tables.py` prints them; tests/docs/test_tables.py keeps the
pages equal to them (the FMUs' variable tables on docs/fmus.md and docs/bench.md,
docs/controllers.md, docs/actuator.md; the loop catalogue in README.md).
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from harness.build.variable_tables import all_tables  # noqa: E402 (after the path)
from harness.ssp.catalogue import LOOPS  # noqa: E402

# which guide page shows each FMU's variable table
VARIABLE_TABLE_PAGES = {
    "SmaWire": "docs/fmus.md",
    "PulleyMechanism": "docs/actuator.md",
    "ElectronicLoad": "docs/bench.md",
    "Daq": "docs/bench.md",
    "PI": "docs/controllers.md",
    "PIFeedForward": "docs/controllers.md",
    "NarmaL2": "docs/controllers.md",
    "CommandSource": "docs/controllers.md",
    "CommandMap": "docs/controllers.md",
}


def catalogue_table() -> str:
    lines = ["| loop | what | stop (s) | step (s) |", "|---|---|---|---|"]
    for name, loop in LOOPS.items():
        system = loop.build()
        lines.append(f"| `{name}` | {loop.summary} | {system.stop_time:g} | {system.step_size:g} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print("## loop catalogue (README.md)\n\n" + catalogue_table() + "\n")
    for identifier, table in all_tables().items():
        print(f"### {identifier} variables ({VARIABLE_TABLE_PAGES[identifier]})\n\n{table}\n")
