"""A sweep's definition checked against the system before any point runs: every swept
name must be a parameter (or input) of one of its components, every value one that
variable's type accepts (numbers for Real, whole numbers within 32 bits for Integer), and
the run options (parameter sets, stop, step, algorithm) valid. A typo then fails at once in
one line instead of marking every point failed. Values outside an FMU's own range are not
refused here: the FMU judges them at initialisation and the point is recorded as failed,
so a sweep may probe the edge of the allowed region."""

from pathlib import Path

from harness.sweeps.points import Point, SweepError


def check_points(ssp: Path, points: list[Point], options: dict) -> None:
    from harness.master.algorithm import MasterError, Simulation, open_package
    from harness.ssp.ssd import SspError

    package = open_package(ssp)
    try:
        try:
            simulation = Simulation(
                package,
                options.get("ssv_files", ()),
                (),
                options.get("algorithm"),
                None,
                options.get("step"),
                options.get("stop"),
            )
        except (MasterError, SspError) as exc:
            raise SweepError(" ".join(str(exc).split())) from None
        seen: dict[str, set] = {}
        for point in points:
            for name, value in point.values.items():
                if value in seen.setdefault(name, set()):
                    continue
                seen[name].add(value)
                component, _, variable = name.partition(".")
                try:
                    simulation._set_parameter({}, component, variable, value, f"swept {name}")
                except MasterError as exc:
                    raise SweepError(" ".join(str(exc).split())) from None
    finally:
        package.close()
