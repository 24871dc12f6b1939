"""Unit definitions written into every modelDescription.xml.

Each unit is given by its SI base-unit exponents, factor and offset (FMI 2.0 `BaseUnit`), so
tools can check connections and convert: value_SI = factor * value + offset.
"""

# name: (exponents over kg, m, s, A, K, mol, cd, rad; factor; offset)
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

UNITS: dict[str, tuple[dict[str, int], float, float]] = {
    "1": ({}, 1.0, 0.0),
    "%": ({}, 0.01, 0.0),
    "s": ({"s": 1}, 1.0, 0.0),
    "Hz": ({"s": -1}, 1.0, 0.0),
    "%/s": ({"s": -1}, 0.01, 0.0),
    "kg": ({"kg": 1}, 1.0, 0.0),
    "mm": ({"m": 1}, 1e-3, 0.0),
    "mm2": ({"m": 2}, 1e-6, 0.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0, 0.0),
    "N/mm": ({"kg": 1, "s": -2}, 1e3, 0.0),
    "MPa": ({"kg": 1, "m": -1, "s": -2}, 1e6, 0.0),
    "GPa": ({"kg": 1, "m": -1, "s": -2}, 1e9, 0.0),
    "MPa/K": ({"kg": 1, "m": -1, "s": -2, "K": -1}, 1e6, 0.0),
    "degC": ({"K": 1}, 1.0, 273.15),
    "mA": ({"A": 1}, 1e-3, 0.0),
    "A": ({"A": 1}, 1.0, 0.0),
    "1/mA": ({"A": -1}, 1e3, 0.0),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0, 0.0),
    "mV": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1e-3, 0.0),
    "mV/mA": ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0, 0.0),
    "V/mm": ({"kg": 1, "m": 1, "s": -3, "A": -1}, 1e3, 0.0),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0, 0.0),
    "Ohm/m": ({"kg": 1, "m": 1, "s": -3, "A": -2}, 1.0, 0.0),
    "Ohm/(m.mA)": ({"kg": 1, "m": 1, "s": -3, "A": -3}, 1e3, 0.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0, 0.0),
    "W/m": ({"kg": 1, "m": 1, "s": -3}, 1.0, 0.0),
    "K": ({"K": 1}, 1.0, 0.0),
    "mA/s": ({"A": 1, "s": -1}, 1e-3, 0.0),
    "1/K": ({"K": -1}, 1.0, 0.0),
    "g/cm3": ({"kg": 1, "m": -3}, 1e3, 0.0),
    "J/(kg.K)": ({"m": 2, "s": -2, "K": -1}, 1.0, 0.0),
    "J/g": ({"m": 2, "s": -2}, 1e3, 0.0),
    "W/(m2.K)": ({"kg": 1, "s": -3, "K": -1}, 1.0, 0.0),
    "Ohm/(m.K)": ({"kg": 1, "m": 1, "s": -3, "A": -2, "K": -1}, 1.0, 0.0),
}


def base_unit_attributes(name: str) -> dict[str, str]:
    """The XML attributes of the `BaseUnit` element of unit `name`."""
    exponents, factor, offset = UNITS[name]
    attrs = {k: str(exponents[k]) for k in _BASE if exponents.get(k)}
    if factor != 1.0:
        attrs["factor"] = repr(factor)
    if offset != 0.0:
        attrs["offset"] = repr(offset)
    return attrs
