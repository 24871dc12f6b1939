"""The calibrated bench's shipped parameter sets, and which of them a catalogue loop takes.

`bench_hypothesis.ssv` applies to every loop (as the parameters of it each loop has); two
companions apply on top of it where its controller needs them: the strain NARMA-L2 loops take
`bench_hypothesis_narma.ssv` (the weights retrained on that bench) and the loops whose
controller is a PI without feed-forward take `bench_hypothesis_pi.ssv` (the integrator
starting at the standby current, which a PI + FF reaches through its feed-forward).
"""

from pathlib import Path

from harness.ssp.catalogue import PARAMETERS

SETS: dict[str, Path | None] = {
    "default": None,  # the thesis's model (spec 2.2), as every loop ships
    "physical": PARAMETERS / "bench_physical.ssv",
    "hypothesis": PARAMETERS / "bench_hypothesis.ssv",
}
#: Strain NARMA-L2 loops under the hypothesis: its plant with the weights retrained on it.
NARMA_SETS = {"hypothesis": PARAMETERS / "bench_hypothesis_narma.ssv"}
#: Loops with a plain PI under the hypothesis: the PI takes over from the standby current.
PI_SETS = {"hypothesis": PARAMETERS / "bench_hypothesis_pi.ssv"}


def controller_fmu(loop: str) -> str | None:
    """The FMU identifier of the loop's `controller` component (None if it has none)."""
    from harness.calibration import _declared

    return _declared(loop).get("controller", (None, None))[0]


def files_for(set_name: str, loop: str) -> list[Path]:
    """The SSV files of a set for one loop, in the order they apply (later ones win)."""
    path = SETS[set_name]
    files = [path] if path else []
    narma = NARMA_SETS.get(set_name)
    if "strain_narma" in loop and narma is not None and narma.is_file():  # (not before training)
        files.append(narma)
    if set_name in PI_SETS and controller_fmu(loop) == "PI":
        files.append(PI_SETS[set_name])
    return files


def hypothesis_files(loop: str) -> list[Path]:
    return files_for("hypothesis", loop)
