"""SSD components made from the FMUs' own variable declarations, so a connector's type and
unit are the FMU's (shared by the catalogue and the actuator loops)."""

from harness.build.fmus import discover
from harness.ssp.ssd import Component, Connector


def declarations() -> dict:
    return {src.identifier: {v.name: v for v in src.slave_class.variables} for src in discover()}


def component(
    fmu: str,
    name: str,
    parameters: dict | None = None,
    description: str = "",
    units: dict[str, str] | None = None,
) -> Component:
    """A component of FMU `fmu` exposing its inputs, outputs and the parameters it sets.

    `units` gives a unit to loop-dependent connectors (a command in % for a strain loop).
    """
    declared = declarations()[fmu]
    parameters = dict(parameters or {})
    unknown = set(parameters) - set(declared)
    if unknown:
        raise KeyError(f"{fmu} has no parameter(s) {sorted(unknown)}")
    connectors = []
    for var in declared.values():
        if var.causality in ("input", "output") or var.name in parameters:
            unit = var.unit or (units or {}).get(var.name)
            connectors.append(Connector(var.name, var.causality, var.type, unit or None))
    return Component(name, f"resources/{fmu}.fmu", connectors, parameters, description=description)
