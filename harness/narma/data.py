"""Training data for NARMA-L2: the open-loop bench (command -> electronic load -> wire -> DAQ,
noise on) co-simulated by the harness master at the controller's 100 Hz, as the thesis's
recorded data were measured.

Two records (140 MPa, 100 mA minimum current, spec 3 and 5):

- the **ramp**, the thesis's characterisation: 100 -> 610 -> 100 mA at 0.22 mA/s (the 0 mA
  part of the thesis ramp is below the 100 mA minimum the thesis trained with);
- **random steps** (an amplitude-modulated pseudo-random binary sequence, APRBS): levels
  uniform in 100-650 mA held for log-uniform durations of 0.01-5 s. The ramp is
  quasi-static: over the 0.2 s the model predicts it never shows how the measurement
  answers a change of current (the load's lag, the rate limits, the DAQ filter), which is
  exactly what g has to learn; the random steps excite it over the whole current range and at the
  switching rates a controller produces. `ramp_only` trains on the ramp alone, as the
  thesis did.

Examples are the companion form's rows at sample k: the y and u delay lines (spaced `tap`
samples, see `examples`), the next current u(k+1) and the target y(k+d). Row k of a
record holds the current applied over the step ending at t_k and the DAQ output at t_k,
which is what the controller sees.
To keep Levenberg-Marquardt within minutes, every `stride`-th example is used (the ramp
changes by 0.0022 mA per sample, so its neighbours carry almost the same information).
Records are cut into 50 s blocks and every fourth block is held out for validation;
examples whose delay window crosses a block edge are dropped, so no held-out sample leaks
into training.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmus.controllers.narma import DELAY
from harness.master.system import run_system
from harness.ssp.catalogue import open_loop

SAMPLE_TIME = 0.01  # s, the controller's clock
MIN_CURRENT = 100.0  # mA, the thesis's NARMA-L2 minimum
MAX_CURRENT = 650.0  # mA
RAMP = {"mode": "triangle", "ramp_start": MIN_CURRENT, "ramp_peak": 610.0, "ramp_rate": 0.22}
HOLD_RANGE = (0.01, 5.0)  # s, log-uniform
BLOCK = 50.0  # s, validation blocks
FEEDBACK_COLUMNS = {"strain": "daq.strain", "resistance": "daq.resistance", "power": "daq.power"}


@dataclass(frozen=True)
class DataConfig:
    seed: int = 1
    ramp_only: bool = False
    aprbs_duration: float = 800.0  # s
    ramp_stride: int = 200
    aprbs_stride: int = 16
    with_ramp: bool = True  # the small test configuration leaves the 77-minute ramp out


@dataclass
class Record:
    """One co-simulated record at 100 Hz: the current command and the three feedbacks."""

    name: str
    current: np.ndarray
    feedback: dict[str, np.ndarray]
    stride: int
    description: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return len(self.current) * SAMPLE_TIME


def aprbs_profile(seed: int, duration: float) -> str:
    """The random-step current profile as a CommandSource step string (mA)."""
    rng = np.random.default_rng(seed)
    times, t = [], 0.0
    low, high = np.log(HOLD_RANGE[0]), np.log(HOLD_RANGE[1])
    while t < duration:
        times.append(t)
        t = round(t + float(np.exp(rng.uniform(low, high))), 2)
    levels = rng.uniform(MIN_CURRENT, MAX_CURRENT, len(times))
    return "; ".join(f"{a:.2f}:{b:.3f}" for a, b in zip(times, levels, strict=True))


def _run_open_loop(fmu_dir: Path, source: dict, stop: float, seed: int, summary: str):
    system = open_loop("narma_data", source, stop, SAMPLE_TIME, summary)
    record = ["command.command", *FEEDBACK_COLUMNS.values()]
    return run_system(system, fmu_dir, sets=[f"daq.seed={seed}"], record=record)


def _record(table, name: str, stride: int, description: str) -> Record:
    return Record(
        name,
        table["command.command"].to_numpy()[1:],  # row 0 is the state before any step
        {fb: table[col].to_numpy()[1:] for fb, col in FEEDBACK_COLUMNS.items()},
        stride,
        description,
    )


def generate(fmu_dir: Path, config: DataConfig) -> list[Record]:
    """Co-simulate the records the configuration asks for (noise seeded by `seed`)."""
    records = []
    if config.with_ramp or config.ramp_only:
        span = 2.0 * (RAMP["ramp_peak"] - RAMP["ramp_start"]) / RAMP["ramp_rate"]
        stop = round(float(np.ceil(span / SAMPLE_TIME)) * SAMPLE_TIME + 5.0, 2)
        text = "ramp 100 -> 610 -> 100 mA at 0.22 mA/s"
        table = _run_open_loop(fmu_dir, RAMP, stop, config.seed, text)
        records.append(_record(table, "ramp", config.ramp_stride, text))
    if not config.ramp_only:
        profile = aprbs_profile(config.seed, config.aprbs_duration)
        text = (
            f"random steps: 100-650 mA uniform, held {HOLD_RANGE[0]:g}-{HOLD_RANGE[1]:g} s "
            f"log-uniform, {config.aprbs_duration:g} s"
        )
        table = _run_open_loop(
            fmu_dir, {"profile": profile}, config.aprbs_duration, config.seed + 1, text
        )
        records.append(_record(table, "aprbs", config.aprbs_stride, text))
    return records


@dataclass
class Examples:
    """Companion-form examples in physical units (normalisation comes later)."""

    y_lines: np.ndarray  # (N, n_y): y(k), ..., y(k - n_y + 1)
    u_lines: np.ndarray  # (N, n_u): u(k), ..., u(k - n_u + 1)
    u_next: np.ndarray  # u(k+1)
    target: np.ndarray  # y(k+d)
    time: np.ndarray  # t_k within its record
    record: np.ndarray  # index of the record

    def __len__(self) -> int:
        return len(self.target)

    def subset(self, mask: np.ndarray) -> "Examples":
        return Examples(*(a[mask] for a in self.__dict__.values()))

    @staticmethod
    def concat(parts: list["Examples"]) -> "Examples":
        return Examples(
            *(
                np.concatenate(arrays)
                for arrays in zip(*(p.__dict__.values() for p in parts), strict=True)
            )
        )


def _interval_means(u: np.ndarray, end: np.ndarray, tap: int) -> np.ndarray:
    """Mean of u over the `tap` samples ending at each index of `end` (inclusive)."""
    cumulative = np.concatenate([[0.0], np.cumsum(u)])
    return (cumulative[end + 1] - cumulative[end + 1 - tap]) / tap


def examples(
    records: list[Record], feedback: str, n_y: int, n_u: int, tap: int = 1
) -> tuple["Examples", "Examples"]:
    """(training, validation) examples of every record for one feedback variable.

    With `tap` > 1 the delay lines are spaced `tap` samples apart: y taps are samples,
    u taps and u(k+1) the mean current over each tap interval, the target y(k + d * tap).
    """
    block = round(BLOCK / SAMPLE_TIME)
    history = max((n_y - 1) * tap, n_u * tap - 1)
    ahead = DELAY * tap
    train, valid = [], []
    for index, rec in enumerate(records):
        y, u = rec.feedback[feedback], rec.current
        k = np.arange(history, len(y) - ahead)
        first, last = (k - history) // block, (k + ahead) // block
        k = k[(first == last) & ((k - history) % rec.stride == 0)]
        ex = Examples(
            np.stack([y[k - i * tap] for i in range(n_y)], axis=1),
            np.stack([_interval_means(u, k - i * tap, tap) for i in range(n_u)], axis=1),
            _interval_means(u, k + tap, tap),
            y[k + ahead],
            k * SAMPLE_TIME,
            np.full(len(k), index),
        )
        held = (k // block) % 4 == 3
        train.append(ex.subset(~held))
        valid.append(ex.subset(held))
    return Examples.concat(train), Examples.concat(valid)
