"""`sma-cosim figures`: regenerate every picture of docs/ from the command a user would run.

Each figure is made by its documented command (`sma-cosim ...` run in this process, `python3
-m ...` in a child process), in a temporary working directory holding one `dist/` built
for all of them, so nothing is written into the caller's tree but the pictures. A command
that draws several figures (the report) runs once. Each PNG is copied into --out through
`harness.common.atomic`, so a picture is either its old or its new whole self; a figure
whose command fails leaves its old picture and is named at the end (exit 1).
"""

import argparse
import contextlib
import io
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.common.errors import UsageError
from harness.ssp.catalogue import SSP_SOURCES

ROOT = SSP_SOURCES.parent  # the project's tree: ssp/, tests/references/
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SMA_COSIM = "sma-cosim"


@dataclass(frozen=True)
class Figure:
    """docs/<name>.png: `made` (relative to the working directory) after `command` ran
    with exit status `status`."""

    name: str
    command: tuple[str, ...]
    made: str
    status: int = 0

    def line(self) -> str:
        return shlex.join(self.command)


def _run(loop: str) -> Figure:
    return Figure(loop, (SMA_COSIM, "run", loop, "--plot", f"{loop}.png"), f"{loop}.png")


_REPORT = (SMA_COSIM, "report")  # the full report: the README's pictures show all plants
_R_A_CHANGED = f"{WIRE['R_A'] * 1.01:.6g}"  # R_A 1 % higher (tests/regression/test_reference)

FIGURES: dict[str, Figure] = {
    f.name: f
    for f in (
        *(
            _run(loop)
            for loop in (
                "strain_pi_ki55",
                "power_piff",
                "strain_narma",
                "power_narma",
                "resistance_pi_ki70",
                "strain_via_power_branches",
            )
        ),
        Figure(
            "characterisation_140MPa",
            (SMA_COSIM, "characterise", "--load", "140", "--out", "results"),
            "results/characterisation_140MPa.png",
        ),
        Figure(
            "daq_resistance_noise",
            (SMA_COSIM, "bench-noise", "--out", "results"),
            "results/daq_resistance_noise.png",
        ),
        Figure(
            "libcosim_strain_pi_ki55",
            (
                "python3",
                "-m",
                "harness.interop.libcosim_run",
                "dist/ssp/strain_pi_ki55.ssp",
                "--plot",
                "libcosim_strain_pi_ki55.png",
            ),
            "libcosim_strain_pi_ki55.png",
        ),
        Figure(
            "narma_strain_prediction",  # weights into the working directory, not fmus/
            (
                SMA_COSIM,
                "train-narma",
                "--feedback",
                "strain",
                "--out",
                "narma_weights",
                "--plots",
                "narma",
            ),
            "narma/narma_strain_140MPa_prediction.png",
        ),
        Figure(
            "reference_check_strain_pi_ki55_wire_resistance",
            (
                SMA_COSIM,
                "reference",
                "check",
                "strain_pi_ki55",
                "--set",
                f"wire.R_A={_R_A_CHANGED}",
                "--refs",
                str(ROOT / "tests" / "references"),
                "--plots",
                "reference",
                "--no-build",
            ),
            "reference/strain_pi_ki55_wire_resistance.png",
            status=1,  # the check fails: that failure is the picture
        ),
        Figure("report_actuator_strain_pi", _REPORT, "report/actuator_strain_pi.png"),
        Figure("report_bode", _REPORT, "report/bode.png"),
        Figure("report_load_validation", _REPORT, "report/load_validation.png"),
        Figure(
            "sweep_strain_pi_ki55",
            (
                SMA_COSIM,
                "sweep",
                "strain_pi_ki55",
                "--grid",
                "controller.Kp=200,300,400",
                "--grid",
                "controller.Ki=30,55,80",
                "--workers",
                "0",  # in this process: the points do not depend on where they run
                "--no-progress",
                "--metrics",
                "--plot",
                "sweep_strain_pi_ki55.png",
            ),
            "sweep_strain_pi_ki55.png",
        ),
        Figure(
            "table9_acceptance",
            (
                "python3",
                "-m",
                "harness.calibration.table9_figure",
                "dist/ssp",
                "table9_acceptance.png",
            ),
            "table9_acceptance.png",
        ),
        Figure(
            "ambient_temperature",
            (
                "python3",
                "-m",
                "harness.calibration.ambient",
                "dist/fmus",
                "ambient_temperature.png",
            ),
            "ambient_temperature.png",
        ),
    )
}


class CommandFailed(RuntimeError):
    pass


def _execute(command: tuple[str, ...], work: Path) -> tuple[int, str]:
    """Run one command in `work`; (exit status, what it printed)."""
    if command[0] == SMA_COSIM:
        from harness.cli.main import main

        buffer = io.StringIO()
        with (
            contextlib.chdir(work),
            contextlib.redirect_stdout(buffer),
            contextlib.redirect_stderr(buffer),
        ):
            code = main(list(command[1:]))
        if code == 130:  # main turned Ctrl-C or SIGTERM into a status: stop here too
            raise KeyboardInterrupt
        return code, buffer.getvalue()
    # `python3 -m harness...`: this interpreter, importing the harness this process runs
    import harness

    source = str(Path(harness.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (source, env.get("PYTHONPATH")) if p)
    done = subprocess.run(
        [sys.executable, *command[1:]],
        cwd=work,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        check=False,
    )
    return done.returncode, done.stdout


def _publish(made: Path, target: Path) -> None:
    """Copy a made PNG over `target` atomically, after checking it is a whole PNG."""
    from harness.common.atomic import replacing

    with made.open("rb") as handle:
        if handle.read(len(PNG_SIGNATURE)) != PNG_SIGNATURE:
            raise CommandFailed(f"{made.name} is not a PNG")
    with replacing(target) as tmp:
        shutil.copyfile(made, tmp)


def _tail(output: str, lines: int = 5) -> str:
    return " | ".join(output.strip().splitlines()[-lines:])


def regenerate(names: list[str], out: Path, echo=print) -> list[str]:
    """Make the named figures into `out`; the names of those that failed."""
    failed: list[str] = []
    outcomes: dict[tuple[str, ...], tuple[int, str]] = {}
    with tempfile.TemporaryDirectory(prefix="sma-cosim-figures-") as folder:
        work = Path(folder)
        start = time.perf_counter()
        code, output = _execute((SMA_COSIM, "build"), work)
        if code != 0:
            raise CommandFailed(f"sma-cosim build failed: {_tail(output)}")
        echo(f"figures: built dist/ in {work} ({time.perf_counter() - start:.1f} s)")
        for i, name in enumerate(names, 1):
            figure = FIGURES[name]
            start = time.perf_counter()
            if figure.command not in outcomes:
                echo(f"[{i}/{len(names)}] {name}: {figure.line()}")
                outcomes[figure.command] = _execute(figure.command, work)
            code, output = outcomes[figure.command]
            made = work / figure.made
            try:
                if code != figure.status:
                    raise CommandFailed(f"exit status {code}, not {figure.status}: {_tail(output)}")
                if not made.is_file():
                    raise CommandFailed(f"no {figure.made} was written: {_tail(output)}")
                _publish(made, out / f"{name}.png")
            except CommandFailed as exc:
                echo(f"[{i}/{len(names)}] {name}: FAILED: {exc}")
                failed.append(name)
                continue
            seconds = time.perf_counter() - start
            echo(f"[{i}/{len(names)}] wrote {out / (name + '.png')} ({seconds:.1f} s)")
    return failed


def cmd_figures(args: argparse.Namespace) -> int:
    from harness.cli.checks import output_folder

    unknown = [n for n in args.only or [] if n not in FIGURES]
    if unknown:
        raise UsageError(
            f"--only: unknown figure(s) {', '.join(unknown)}; see `sma-cosim figures --list`"
        )
    names = list(dict.fromkeys(args.only)) if args.only else list(FIGURES)
    if args.list:
        width = max(len(n) for n in names)
        for name in names:
            print(f"{name:{width}s}  {FIGURES[name].line()}  -> {FIGURES[name].made}")
        return 0
    out = output_folder(args.out)  # the commands run in a folder of their own
    failed = regenerate(names, out)
    if failed:
        raise RuntimeError(f"{len(failed)} figure(s) not regenerated: {', '.join(failed)}")
    print(f"figures: {len(names)} picture(s) regenerated in {out}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "figures", help="regenerate docs/*.png, each from the documented command that makes it"
    )
    p.add_argument("--out", default="docs", help="folder of the pictures (default docs/)")
    p.add_argument("--only", nargs="+", metavar="NAME", help="these figures (see --list)")
    p.add_argument("--list", action="store_true", help="each figure and the command making it")
    p.set_defaults(func=cmd_figures)
