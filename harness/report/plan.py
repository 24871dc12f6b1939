"""What the reproduction report runs: every catalogue loop, classified by the thesis
experiment it belongs to, and the load variants of the single-wire loops (spec 7).

Loops are read from the catalogue by their names (`<feedback>_pi_ki<Ki>`, `<feedback>_piff`,
`<feedback>_narma`, `strain_via_<variable>`, `actuator_<feedback>_<controller>`), so a loop
added to the catalogue appears in the report without a change here.
"""

import re
from dataclasses import dataclass

from harness.ssp.catalogue import LOOPS, PARAMETERS

#: Single-wire plants of the thesis: label -> load-variant parameter set (None: the loops'
#: own 140 MPa dead weight).
PLANTS = {
    "140 MPa": None,
    "90 MPa": "load_90MPa.ssv",
    "210 MPa": "load_210MPa.ssv",
    "spring": "load_spring.ssv",
}
ACTUATOR = "actuator"
FEEDBACKS = ("strain", "resistance", "power")
QUICK_LOOPS = (
    "strain_pi_ki55",
    "resistance_pi_ki35",
    "power_pi_ki49",
    "strain_via_resistance",
    "strain_via_power_branches",
    "actuator_strain_pi",
)
QUICK_LOAD_LOOPS = ("strain_pi_ki55",)
QUICK_PLANTS = ("140 MPa", "210 MPa")
QUICK_STOP = 100.0  # s: the first two command steps of each profile

_PI = re.compile(r"^(?:actuator_)?(strain|resistance|power)_pi(?:_ki(\d+))?$")
_OTHER = re.compile(r"^(?:actuator_)?(strain|resistance|power)_(piff|narma)$")
_VIA = re.compile(r"^strain_via_(resistance|power)(_branches)?$")
_KI = re.compile(r"\bKi (\d+)")  # in a loop's summary (the actuator's names carry no Ki)


@dataclass(frozen=True)
class LoopRun:
    """One closed-loop run of the report."""

    loop: str  # catalogue name
    plant: str  # a PLANTS label or ACTUATOR
    feedback: str  # strain / resistance / power / indirect
    controller: str  # row label of the tables
    ssv: str | None = None  # load variant (file name in ssp/parameters)

    @property
    def key(self) -> str:
        """Unique file stem of the run's pictures."""
        suffix = "" if self.ssv is None else "_" + self.ssv.removesuffix(".ssv")
        return f"{self.loop}{suffix}"

    def ssv_files(self) -> list[str]:
        return [] if self.ssv is None else [str(PARAMETERS / self.ssv)]


def classify(name: str) -> tuple[str, str] | None:
    """(feedback, controller label) of a closed catalogue loop, None for open loops."""
    if m := _PI.match(name):
        ki = m.group(2)
        if ki is None and name in LOOPS:
            found = _KI.search(LOOPS[name].summary)
            ki = found.group(1) if found else None
        return m.group(1), f"PI Ki {ki}" if ki else "PI"
    if m := _OTHER.match(name):
        return m.group(1), {"piff": "PI + feed-forward", "narma": "NARMA-L2"}[m.group(2)]
    if m := _VIA.match(name):
        maps = " (branch maps)" if m.group(2) else ""
        return "indirect", f"strain via {m.group(1)}{maps}"
    return None


def closed_loop_runs(quick: bool = False) -> list[LoopRun]:
    runs = []
    for name in LOOPS:
        kind = classify(name)
        if kind is None or (quick and name not in QUICK_LOOPS):
            continue
        feedback, controller = kind
        if name.startswith("actuator_"):
            runs.append(LoopRun(name, ACTUATOR, feedback, controller))
            continue
        plants = PLANTS if feedback != "indirect" else {"140 MPa": None}
        for plant, ssv in plants.items():
            if (
                quick
                and ssv is not None
                and (name not in QUICK_LOAD_LOOPS or plant not in QUICK_PLANTS)
            ):
                continue
            runs.append(LoopRun(name, plant, feedback, controller, ssv))
    return runs
