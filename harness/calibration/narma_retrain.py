"""NARMA-L2 strain weights retrained on a calibrated bench (issue 17, item 4), as a weight set
of its own beside the default one the catalogue and its references use.

    python3 -m harness.calibration.narma_retrain [--set bench_hypothesis] [--epochs N]

The training is `sma-cosim train-narma`'s (harness/narma: the thesis ramp plus the random
current steps, co-simulated through load, wire and DAQ, then Levenberg-Marquardt), with the
set's plant and bench parameters applied to the open-loop data runs. It writes
`fmus/controllers/narma_weights/narma_strain_140MPa_<set>.json` (the FMU takes a weight
name as its `weights` parameter; rebuild the FMUs to carry the new file) and
`ssp/parameters/<set>_narma.ssv`: the set's parameters that a strain NARMA-L2 loop has,
plus `controller.weights` naming the new file.
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

from fmus.controllers.narma import WEIGHTS_DIR, weights_name
from harness.common import atomic
from harness.master.system import run_system
from harness.narma import data, pipeline
from harness.ssp import ssv
from harness.ssp.catalogue import PARAMETERS, open_loop
from harness.ssp.components import declarations as _declarations

FEEDBACK = "strain"


def weights_for(set_name: str) -> str:
    return weights_name(FEEDBACK).replace(".json", f"_{set_name}.json")


def plant_values(set_name: str) -> dict:
    """The set's parameters of the open-loop bench (wire, load, DAQ): what the data sees."""
    values = ssv.read(PARAMETERS / f"{set_name}.ssv")
    system = open_loop("narma_data", {"profile": "0:0"}, 1.0, data.SAMPLE_TIME, "")
    declarations = _declarations()
    have = {c.name: set(declarations[Path(c.source).stem]) for c in system.components}
    return {k: v for k, v in values.items() if k.partition(".")[2] in have.get(k.split(".")[0], ())}


def _sets(values: dict) -> list[str]:
    return [f"{k}={str(v).lower() if isinstance(v, bool) else repr(v)}" for k, v in values.items()]


def generate(fmu_dir: Path, config: data.DataConfig, values: dict) -> list[data.Record]:
    """data.generate with the set's parameters applied to every data run."""
    original = data._run_open_loop

    def run_open_loop(fmu_dir, source, stop, seed, summary):
        system = open_loop("narma_data", source, stop, data.SAMPLE_TIME, summary)
        record = ["command.command", *data.FEEDBACK_COLUMNS.values()]
        sets = [*_sets(values), f"daq.seed={seed}"]
        return run_system(system, fmu_dir, sets=sets, record=record)

    data._run_open_loop = run_open_loop
    try:
        return data.generate(fmu_dir, config)
    finally:
        data._run_open_loop = original


def retrain(
    fmu_dir: Path,
    set_name: str = "bench_hypothesis",
    epochs: int | None = None,
    config: data.DataConfig | None = None,
    out_dir: Path = Path(WEIGHTS_DIR),
    plot_dir: Path = Path("results/narma"),
    echo=print,
) -> Path:
    values = plant_values(set_name)
    config = config or data.DataConfig()
    start = time.perf_counter()
    records = generate(fmu_dir, config, values)
    echo(
        f"data on {set_name}: {', '.join(f'{r.name} {r.duration:g} s' for r in records)} "
        f"in {time.perf_counter() - start:.0f} s"
    )
    training = pipeline.TrainingConfig(dataset=config, epochs=epochs)
    command = f"python3 -m harness.calibration.narma_retrain --set {set_name}" + (
        f" --epochs {epochs}" if epochs else ""
    )
    with tempfile.TemporaryDirectory(prefix="narma_retrain_") as tmp:
        outcome = pipeline.train_feedback(records, FEEDBACK, training, Path(tmp), plot_dir, command)
        weights = json.loads(outcome.path.read_text())
    weights["training"]["plant"] = {"parameter set": f"ssp/parameters/{set_name}.ssv", **values}
    target = Path(out_dir) / weights_for(set_name)
    pipeline.write_json(target, weights)
    echo(
        f"wrote {target} ({outcome.epochs} epochs, {outcome.seconds:.0f} s, {outcome.stop}; "
        f"validation rmse {outcome.figures['validation']['rmse']:.4g} %)"
    )
    write_narma_set(set_name)
    return target


def write_narma_set(set_name: str) -> Path:
    """`<set>_narma.ssv`: the set's plant and bench for a strain NARMA-L2 loop + weights."""
    from harness.calibration.tables import applicable

    values, _ = applicable(ssv.read(PARAMETERS / f"{set_name}.ssv"), "strain_narma")
    values["controller.weights"] = weights_for(set_name)
    target = PARAMETERS / f"{set_name}_narma.ssv"
    with atomic.replacing(target) as tmp:
        ssv.write(
            tmp,
            f"{set_name}_narma",
            values,
            f"{set_name}.ssv for the strain NARMA-L2 loops, with the weights retrained on it "
            "(harness/calibration/narma_retrain.py; docs/calibration.md)",
        )
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m harness.calibration.narma_retrain")
    parser.add_argument("--set", default="bench_hypothesis")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--aprbs-seconds", type=float, default=None)
    parser.add_argument("--fmus", type=Path, default=Path("dist/fmus"))
    parser.add_argument("--only-ssv", action="store_true", help="rewrite <set>_narma.ssv only")
    args = parser.parse_args(argv)
    if args.only_ssv:
        print(write_narma_set(args.set))
        return 0
    config = data.DataConfig()
    if args.aprbs_seconds:
        config = data.DataConfig(aprbs_duration=args.aprbs_seconds)
    retrain(args.fmus, args.set, args.epochs, config)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
