"""Design-time fits on the plant's ramp characterisation (spec 2.1, 5), as the thesis did in
MATLAB: the inverse models of the feed-forward controller (current from strain and from
resistance, heating and cooling branch) and the strain -> resistance and strain -> power
maps of indirect control. The thesis's own strain -> resistance polynomial is the
CommandMap's default, but it was fitted on the thesis's wire: on this plant it is up to
0.47 Ohm/m (0.3 % strain) off the mid-line, so the catalogue's loop uses the refit.

Fits run on the wire FMU's own characterisation (harness.analysis.characterisation) and are written
as SSP parameter sets under ssp/parameters/, which the loops bind to the FMUs.
"""

from pathlib import Path

import numpy as np

from fmus.controllers.inverse import DEGREE, BranchInverse
from harness.analysis import characterisation as ch
from harness.ssp import ssv

#: Part of each branch's swing that the inverse models are fitted on: the transformation
#: without its flat tails, where current is not a function of the feedback variable.
FIT_RANGE = (0.02, 0.98)
#: Orders of the strain maps, as the thesis's: 5th for resistance, 3rd for power (spec 2.1).
STRAIN_MAP_DEGREE = {"resistance": 5, "power": 3}


def _transformation_part(result, mask, variable: str) -> tuple[np.ndarray, np.ndarray]:
    """(feedback value, current) of one branch where it changes monotonically with current."""
    y, current = result[variable][mask], result["current"][mask]
    order = np.argsort(current)
    y, current = y[order], current[order]
    if variable == "resistance":  # the martensite line rises before the drop: start at its peak
        peak = int(np.argmax(y))
        y, current = y[peak:], current[peak:]
    lo, hi = y.min(), y.max()
    span = hi - lo
    keep = (y >= lo + FIT_RANGE[0] * span) & (y <= lo + FIT_RANGE[1] * span)
    return y[keep], current[keep]


def fit_branch_inverse(result: np.ndarray, variable: str) -> BranchInverse:
    branches = ch.Branches.of(result)
    heat_y, heat_i = _transformation_part(result, branches.heating, variable)
    cool_y, cool_i = _transformation_part(result, branches.cooling, variable)
    low = float(max(heat_y.min(), cool_y.min()))
    high = float(min(heat_y.max(), cool_y.max()))
    center, scale = 0.5 * (low + high), 0.5 * (high - low)
    fits = [
        tuple(float(c) for c in np.polynomial.polynomial.polyfit((y - center) / scale, i, DEGREE))
        for y, i in ((heat_y, heat_i), (cool_y, cool_i))
    ]
    return BranchInverse(fits[0], fits[1], center, scale, low, high)


def _branch_values(result: np.ndarray, variable: str) -> tuple[np.ndarray, np.ndarray, ...]:
    """(strain grid, variable on the heating branch, on the cooling branch) over FIT_RANGE."""
    branches = ch.Branches.of(result)
    top = float(result["strain"].max())
    strain = np.linspace(FIT_RANGE[0] * top, FIT_RANGE[1] * top, 400)

    def value_at(mask):
        s, y = result["strain"][mask], result[variable][mask]
        s, first = np.unique(s, return_index=True)
        return np.interp(strain, s, y[first])

    return strain, value_at(branches.heating), value_at(branches.cooling)


def _fit(strain: np.ndarray, values: np.ndarray, degree: int) -> tuple[float, ...]:
    return tuple(float(c) for c in np.polynomial.polynomial.polyfit(strain, values, degree))


def fit_strain_map(result: np.ndarray, variable: str) -> tuple[tuple[float, ...], float, float]:
    """Mid-line of a feedback variable against strain between the two branches (the thesis's
    indirect-control maps): (coefficients lowest power first, strain min, strain max)."""
    strain, heating, cooling = _branch_values(result, variable)
    mid = 0.5 * (heating + cooling)
    return _fit(strain, mid, STRAIN_MAP_DEGREE[variable]), 0.0, float(result["strain"].max())


def fit_strain_map_branches(result: np.ndarray, variable: str) -> dict[str, float | bool]:
    """CommandMap parameters of a two-branch map (heating c, cooling cool_c; 5th order)."""
    strain, heating, cooling = _branch_values(result, variable)
    values: dict[str, float | bool] = {"branches": True}
    for prefix, branch in (("c", heating), ("cool_c", cooling)):
        values |= {f"{prefix}{i}": c for i, c in enumerate(_fit(strain, branch, DEGREE))}
    return values | {"input_min": 0.0, "input_max": float(result["strain"].max())}


def write_parameter_sets(
    fmu: Path, out: Path, load: str, parameters: dict, strain_scale: float = 1.0
) -> list[Path]:
    """Characterise the plant, fit, and write the five parameter sets; return their paths.

    `strain_scale` turns the wire's strain into the strain the loop feeds back: on the
    actuator the LVDT sees the end-effector, which the pulley path's losses shorten."""
    result = ch.run_ramp(fmu, parameters)
    if strain_scale != 1.0:
        result = result.copy()
        result["strain"] *= strain_scale
    written = []
    for variable in ("strain", "resistance"):
        fit = fit_branch_inverse(result, variable)
        path = out / f"feedforward_{variable}_{load}.ssv"
        ssv.write(
            path,
            f"feedforward_{variable}_{load}",
            fit.parameters(),
            f"Inverse {variable} model (current in mA) fitted on the wire FMU's ramp "
            f"characterisation at load {load}; for the PIFeedForward FMU",
        )
        written.append(path)
    for variable, unit in (("resistance", "Ohm/m"), ("power", "W/m")):
        coefficients, low, high = fit_strain_map(result, variable)
        values = {f"c{i}": (coefficients[i] if i < len(coefficients) else 0.0) for i in range(6)}
        values |= {"input_min": low, "input_max": high}
        path = out / f"map_strain_to_{variable}_{load}.ssv"
        ssv.write(
            path,
            f"map_strain_to_{variable}_{load}",
            values,
            f"Strain (%) to {variable} ({unit}) mid-line fitted on the wire FMU's ramp "
            f"characterisation at load {load}; for the CommandMap FMU",
        )
        written.append(path)
    path = out / f"map_strain_to_power_branches_{load}.ssv"
    ssv.write(
        path,
        f"map_strain_to_power_branches_{load}",
        fit_strain_map_branches(result, "power"),
        f"Strain (%) to power (W/m) on the heating and on the cooling branch, fitted on the "
        f"wire FMU's ramp characterisation at load {load}; for the CommandMap FMU",
    )
    written.append(path)
    return written
