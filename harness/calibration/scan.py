"""A grid over a few parameters around a least-squares fit, judged by Table 9's acceptance
counts rather than by the cost.

Why: the fit minimises the sum of squared log residuals, a smooth stand-in for what issue 17
accepts (counts of times within a factor 2 and within +-30 %, overshoots within 10
points). Near the optimum the two disagree: the step metrics are piecewise (a settling time
jumps when a response creeps along the 2 % band's edge), so a point of slightly higher cost
can bring more rows inside their bands. The grid runs through the same Evaluator as the
fit (the sweep machinery, one cached file per point: a killed scan resumes).

    python3 -m harness.calibration.scan --ssv ssp/parameters/wire_thermal.ssv \
        --grid controller.error_scale=0.26,0.28,0.30 --grid wire.minor_slope_T=0.011,0.013 \
        --fix wire.latent_heat=29.77 --out results/scan
"""

import argparse
import itertools
from pathlib import Path

from harness.calibration import _steps, parse_parameter
from harness.calibration.acceptance import PI_LOOPS, STOP, TABLE9, judge_values
from harness.calibration.fit import Evaluator
from harness.calibration.targets import MetricTarget, read_metrics


def _pairs(texts: list[str]) -> dict[str, list[float]]:
    out = {}
    for text in texts:
        name, _, values = text.partition("=")
        out[name.strip()] = [float(v) for v in values.split(",")]
    return out


def scan(
    grid: dict[str, list[float]],
    fixed: dict[str, float],
    ssv_files: tuple = (),
    loops: tuple = PI_LOOPS,
    out: Path = Path("results/scan"),
    stop: float = STOP,
    ssp_of=None,
    log=print,
) -> list[tuple]:
    """Every grid point's (acceptance, cost, values), best first."""
    for name, values in {**grid, **{k: [v] for k, v in fixed.items()}}.items():
        spec = parse_parameter(name, list(loops))  # the physical range, as the fit's
        for v in values:
            if not spec.table[0] <= v <= spec.table[1]:
                raise ValueError(f"{name}={v} leaves its physical range {spec.table}")
    if ssp_of is None:
        from harness.ssp.workspace import ssp_path

        ssp_of = ssp_path
    steps = {loop: _steps(loop) for loop in loops}
    targets = read_metrics(TABLE9, lambda lp: steps[lp][0], only=set(loops))
    evaluator = Evaluator(
        {loop: Path(ssp_of(loop)) for loop in loops},
        Path(out) / "cache",
        {loop: steps[loop][1] for loop in loops},
        targets,
        [],
        ssv_files=tuple(str(Path(f).resolve()) for f in ssv_files),
        stop=stop,
        log=log,
    )
    names = list(grid)
    points = [
        {**fixed, **dict(zip(names, combo, strict=True))}
        for combo in itertools.product(*grid.values())
    ]
    ranked = []
    for entry in evaluator.batch(points):

        def lookup(loop, step, metric, entry=entry):
            return evaluator.simulated(MetricTarget(loop, step, metric, 1.0), entry)

        verdict = judge_values(lookup)
        ranked.append((verdict, entry.cost, entry.values))
    ranked.sort(
        key=lambda r: (
            -sum(ok for _, _, ok in r[0].lines.values()),
            -(r[0].within_close + r[0].within_factor + r[0].overshoot_ok + r[0].ss_ok),
            r[1],
        )
    )
    return ranked


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m harness.calibration.scan")
    parser.add_argument("--grid", action="append", default=[], help="NAME=v1,v2,...")
    parser.add_argument("--fix", action="append", default=[], help="NAME=value")
    parser.add_argument("--ssv", action="append", default=[])
    parser.add_argument("--out", type=Path, default=Path("results/scan"))
    parser.add_argument("--top", type=int, default=8)
    args = parser.parse_args(argv)
    fixed = {k: v[0] for k, v in _pairs(args.fix).items()}
    ranked = scan(_pairs(args.grid), fixed, tuple(args.ssv), out=args.out)
    for verdict, cost, values in ranked[: args.top]:
        print(f"cost {cost:8.3f}  " + "  ".join(f"{k}={v:.5g}" for k, v in values.items()))
        print(f"    {verdict.summary()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
