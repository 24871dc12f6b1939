"""`sma-cosim calibrate`: fit FMU parameters of catalogue loops to measured step metrics
and/or time series (harness/calibration); writes an SSV parameter set and a report."""

import argparse


def _series(text: str) -> tuple[str, str, float]:
    """LOOP=CSV or LOOP=CSV:WEIGHT"""
    loop, sep, rest = text.partition("=")
    if not sep or not loop.strip() or not rest:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LOOP=CSV[:WEIGHT]")
    path, _, weight = rest.rpartition(":")
    try:
        return loop.strip(), path, float(weight)
    except ValueError:
        return loop.strip(), rest, 1.0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from harness.calibration import calibrate
    from harness.common.errors import UsageError

    if args.workers < 0:
        raise UsageError(f"--workers {args.workers}: must be 0 or more")
    sets = {}
    for text in args.set or []:
        name, sep, value = text.partition("=")
        if not sep or "." not in name:
            raise UsageError(f"--set {text!r}: expected component.variable=value")
        sets[name.strip()] = value.strip()
    result = calibrate(
        args.loop,
        args.param,
        metrics=args.metrics,
        series=args.series or [],
        out=args.out,
        ssv_files=tuple(args.ssv or ()),
        sets=sets,
        method=args.method,
        max_evaluations=args.max_evaluations,
        workers=args.workers,
        scheduler=args.scheduler,
        stop=args.stop,
        name=args.name,
        plots=not args.no_plots,
    )
    print(f"{'parameter':28s} {'initial':>10s} {'fitted':>10s}   bounds")
    for p in result.parameters:
        print(
            f"{p.name:28s} {p.initial:10.5g} {result.values[p.name]:10.5g}   {p.low:g}..{p.high:g}"
        )
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit FMU parameters of catalogue loops to measured step metrics / time series",
    )
    p.add_argument("--loop", action="append", required=True, help="catalogue loop (repeatable)")
    p.add_argument(
        "--param",
        action="append",
        required=True,
        help="component.variable[=low:high[:initial]] to fit (repeatable); bounds default to "
        "the FMU variable's physical min / max and may not leave it",
    )
    p.add_argument(
        "--metrics", help="step-metric targets: CSV with loop,step,metric,value[,weight]"
    )
    p.add_argument(
        "--series",
        action="append",
        type=_series,
        help="time-series target LOOP=CSV[:WEIGHT] (columns time and component.variable)",
    )
    p.add_argument("--ssv", action="append", help="parameter set applied to every run")
    p.add_argument("--set", action="append", help="component.variable=value for every run")
    p.add_argument(
        "--method",
        choices=["lsq", "de"],
        default="lsq",
        help="bounded least squares (default) or differential evolution",
    )
    p.add_argument("--max-evaluations", type=int, default=200, help="budget of runs")
    p.add_argument("--workers", type=int, default=0, help="local worker processes (0: this one)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler")
    p.add_argument("--stop", type=float, help="stop time of every run (s)")
    p.add_argument("--name", default="calibrated", help="name of the SSV parameter set")
    p.add_argument("--out", default="results/calibration", help="output and cache folder")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    p.set_defaults(func=cmd_calibrate)
