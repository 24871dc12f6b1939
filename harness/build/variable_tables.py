"""Markdown tables of FMU interfaces, generated from the variable declarations so the guide
cannot drift from the code (a test compares them).
Run `python3 -m harness.build.variable_tables`."""

import math

from harness.build.fmus import discover


def _value(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _range(var) -> str:
    if math.isinf(var.min) and math.isinf(var.max):
        return "finite"
    return var.range_text()


def variable_table(slave_class) -> str:
    lines = [
        "| variable | causality | unit | default | allowed | description |",
        "|---|---|---|---|---|---|",
    ]
    for var in slave_class.variables:
        allowed = "" if var.causality == "output" else _range(var)
        lines.append(
            f"| `{var.name}` | {var.causality} | {var.unit} | {_value(var.start)} | "
            f"{allowed} | {var.description} |"
        )
    return "\n".join(lines)


def all_tables() -> dict[str, str]:
    return {src.identifier: variable_table(src.slave_class) for src in discover()}


if __name__ == "__main__":
    for identifier, table in all_tables().items():
        print(f"### {identifier}\n\n{table}\n")
