"""`sma-cosim train-narma`: data -> Levenberg-Marquardt -> weight file + report, per feedback.

One co-simulated data set serves all three feedback variables (the DAQ measures strain,
resistance and power at once), so `--all` simulates once and trains three times.
"""

import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import scipy

from fmus.controllers.narma import WEIGHTS_DIR, weights_name
from fmus.sma_wire.model import DEFAULTS as WIRE
from fmus.sma_wire.model import LOAD_CASES_KG
from harness.narma import data, report
from harness.narma.train import N_U, N_Y, THESIS_EPOCHS, evaluation, train, weight_file, write_json
from harness.ssp.catalogue import FEEDBACK_UNITS

#: Delay-line spacing in 100 Hz samples (design choice, see README): 0.1 s taps make the
#: model predict 0.2 s ahead, about the bench's loop delay. With 1-sample taps the model
#: predicts 20 ms ahead, where the current has not yet reached the wire, g is ~0 and the
#: inverse law chatters between its limits.
TAP = 10


@dataclass(frozen=True)
class TrainingConfig:
    dataset: data.DataConfig = field(default_factory=data.DataConfig)
    tap: int = TAP
    n_y: int = N_Y
    n_u: int = N_U
    epochs: int | None = None  # None: the thesis's per feedback variable


@dataclass
class Outcome:
    feedback: str
    path: Path
    png: Path
    figures: dict
    epochs: int
    seconds: float
    stop: str


def train_feedback(
    records: list[data.Record],
    feedback: str,
    config: TrainingConfig,
    out_dir: Path = Path(WEIGHTS_DIR),
    plot_dir: Path = Path("results/narma"),
    command: str = "",
) -> Outcome:
    train_ex, valid_ex = data.examples(records, feedback, config.n_y, config.n_u, config.tap)
    epochs = config.epochs or THESIS_EPOCHS[feedback]
    model = train(train_ex, epochs, config.dataset.seed)
    figures = evaluation(model, train_ex, valid_ex)
    unit = FEEDBACK_UNITS[feedback]
    suffix = "_ramp_only" if config.dataset.ramp_only else ""
    name = weights_name(feedback).replace(".json", f"{suffix}.json")
    png = plot_dir / name.replace(".json", "_prediction.png")
    meta = {
        "command": command,
        "seed": config.dataset.seed,
        "data": asdict(config.dataset),
        "records": [
            {"name": r.name, "about": r.description, "seconds": r.duration, "stride": r.stride}
            for r in records
        ],
        "plant": {"wire.mass (kg)": LOAD_CASES_KG[140], "wire.length (mm)": WIRE["length"]},
        "validation_split": f"every 4th {data.BLOCK:g} s block of each record held out",
        "tap": config.tap,
        "epochs": model.epochs,
        "epoch_meaning": "one Levenberg-Marquardt iteration (one Jacobian evaluation)",
        "residual_evaluations": model.nfev,
        "stop": model.stop,
        "errors": figures,
        "plot": str(png),
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
        },
    }
    path = out_dir / name
    write_json(
        path,
        weight_file(model, feedback, unit, train_ex, (config.n_y, config.n_u, config.tap), meta),
    )
    if len(valid_ex):
        title = (
            f"NARMA-L2 {feedback}: held-out one-step-ahead prediction "
            f"(d = 2 taps of {config.tap * data.SAMPLE_TIME:g} s)"
        )
        report.plot_prediction(
            valid_ex, model.predict(valid_ex), [r.name for r in records], title, unit, png
        )
    return Outcome(feedback, path, png, figures, model.epochs, model.seconds, model.stop)


def run(
    fmu_dir: Path,
    feedbacks: list[str],
    config: TrainingConfig,
    out_dir: Path = Path(WEIGHTS_DIR),
    plot_dir: Path = Path("results/narma"),
    echo=print,
) -> list[Outcome]:
    start = time.perf_counter()
    records = data.generate(fmu_dir, config.dataset)
    echo(
        "data: "
        + ", ".join(f"{r.name} {r.duration:g} s" for r in records)
        + f" co-simulated in {time.perf_counter() - start:.1f} s"
    )
    command = "sma-cosim " + " ".join(sys.argv[1:]) if sys.argv else ""
    return [
        train_feedback(records, fb, config, out_dir, plot_dir, command.strip()) for fb in feedbacks
    ]
