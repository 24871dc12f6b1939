"""Design-time and run-time tooling around the FMUs: build, the SSP master, analysis, CLI.

`harness.run(ssp, ...)` is the Python face of `sma-cosim run`: it returns the recorded table
(a pandas DataFrame, metadata in `.attrs`).
"""


def run(ssp, **options):
    """Run an SSP loop; see `harness.master.algorithm.run` for the options."""
    from harness.master.algorithm import run as _run

    return _run(ssp, **options)


__all__ = ["run"]
