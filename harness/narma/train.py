"""Levenberg-Marquardt training of the companion-form networks and the weight file.

scipy's `least_squares(method="lm")` (MINPACK's lmder) with the analytic Jacobian of
`network.py`. One **epoch is one LM iteration**, i.e. one Jacobian evaluation, as in MATLAB's
`trainlm` (each iteration may evaluate the residuals more than once while it adapts the
damping; MINPACK's `max_nfev` counts those, so it is not used as the limit): the Jacobian
callback counts and stops the solver at the start of iteration `epochs + 1`, returning the
point reached after `epochs` iterations. Its tolerances (x, f and gradient) are set near
machine precision so the issue's epoch counts are what runs (the power network's gradient
test at its default 1e-8 ended it after 2688 of 3000); it may still stop earlier on them
(reported). Inputs and target are mapped to [-1, 1] by their training minimum and maximum
(MATLAB's `mapminmax`); the initial weights come from the seed, so the same seed and data
give the same weights.
"""

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from fmus.controllers.narma import DELAY, WEIGHTS_FORMAT, WEIGHTS_VERSION
from harness.common.atomic import write_text
from harness.narma import network
from harness.narma.data import SAMPLE_TIME, Examples

#: Epochs per feedback variable, as the thesis (spec 5).
THESIS_EPOCHS = {"strain": 1000, "resistance": 1000, "power": 3000}
N_Y, N_U = 2, 3  # MATLAB's NARMA-L2 defaults: 2 delayed plant outputs, 3 delayed inputs
HIDDEN = 5  # neurons per network (spec 5)
#: The direction the feedback moves when the current rises (resistance falls: spec 5's
#: positive feedback). Over the 20 ms the model predicts, the data barely determine g's
#: sign, so the FMU's guard holds g to this direction, known from the physics.
DIRECTION = {"strain": 1.0, "resistance": -1.0, "power": 1.0}


@dataclass(frozen=True)
class Normalisation:
    y_center: float
    y_scale: float
    u_center: float
    u_scale: float

    @classmethod
    def of(cls, ex: Examples) -> "Normalisation":
        y = np.concatenate([ex.y_lines.ravel(), ex.target])
        u = np.concatenate([ex.u_lines.ravel(), ex.u_next])
        return cls(
            float((y.max() + y.min()) / 2),
            float((y.max() - y.min()) / 2),
            float((u.max() + u.min()) / 2),
            float((u.max() - u.min()) / 2),
        )

    def inputs(self, ex: Examples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, u(k+1), target), normalised."""
        x = np.hstack(
            [
                (ex.y_lines - self.y_center) / self.y_scale,
                (ex.u_lines - self.u_center) / self.u_scale,
            ]
        )
        return (
            x,
            (ex.u_next - self.u_center) / self.u_scale,
            (ex.target - self.y_center) / self.y_scale,
        )


class _EpochsDone(Exception):
    def __init__(self, theta: np.ndarray) -> None:
        self.theta = theta


@dataclass
class Trained:
    layout: network.Layout
    theta: np.ndarray
    norm: Normalisation
    epochs: int  # LM iterations done
    nfev: int
    stop: str
    seconds: float

    def predict(self, ex: Examples) -> np.ndarray:
        """One-step-ahead prediction of y(k+d) from measured history (physical units)."""
        x, u_next, _ = self.norm.inputs(ex)
        f, g = network.evaluate(self.layout, self.theta, x)
        return self.norm.y_center + self.norm.y_scale * (f + g * u_next)

    def g_values(self, ex: Examples) -> np.ndarray:
        x, _, _ = self.norm.inputs(ex)
        return network.evaluate(self.layout, self.theta, x)[1]


def train(train_ex: Examples, epochs: int, seed: int, hidden: int = HIDDEN) -> Trained:
    norm = Normalisation.of(train_ex)
    x, u_next, target = norm.inputs(train_ex)
    layout = network.Layout(n_in=x.shape[1], hidden=hidden)
    theta0 = layout.initial(np.random.default_rng(seed))
    count = {"jac": 0, "fun": 0}

    def fun(theta):
        count["fun"] += 1
        return network.residuals(layout, theta, x, u_next, target)

    def jac(theta):
        count["jac"] += 1
        if count["jac"] > epochs:
            raise _EpochsDone(theta.copy())
        return network.jacobian(layout, theta, x, u_next)

    start = time.perf_counter()
    try:
        result = least_squares(
            fun,
            theta0,
            jac=jac,
            method="lm",
            max_nfev=100 * epochs,
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
        )
        theta, stop = result.x, f"MINPACK stopped: {result.message}"
    except _EpochsDone as done:
        theta, stop = done.theta, f"{epochs} epochs done"
    done = min(count["jac"], epochs)
    return Trained(layout, theta, norm, done, count["fun"], stop, time.perf_counter() - start)


def mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((np.asarray(a) - np.asarray(b)) ** 2))


def evaluation(model: Trained, train_ex: Examples, valid_ex: Examples) -> dict:
    """Final mean-squared errors, physical units, with persistence (y(k+d) = y(k)) beside."""
    span = 2.0 * model.norm.y_scale
    out = {}
    for name, ex in (("training", train_ex), ("validation", valid_ex)):
        if len(ex) == 0:
            continue
        err = mse(model.predict(ex), ex.target)
        out[name] = {
            "examples": len(ex),
            "mse": err,
            "rmse": err**0.5,
            "rmse_of_span": err**0.5 / span,
            "mse_persistence": mse(ex.y_lines[:, 0], ex.target),
        }
    return out


def weight_file(
    model: Trained, feedback: str, unit: str, train_ex: Examples, delays: tuple, meta: dict
) -> dict:
    """The versioned JSON the NarmaL2 FMU reads; `delays` is (n_y, n_u, tap)."""
    g = model.g_values(train_ex)
    sign = DIRECTION[feedback]
    return {
        "format": WEIGHTS_FORMAT,
        "format_version": WEIGHTS_VERSION,
        "feedback": feedback,
        "unit": unit,
        "d": DELAY,
        "n_y": delays[0],
        "n_u": delays[1],
        "tap": delays[2],
        "hidden": model.layout.hidden,
        "sample_time": SAMPLE_TIME,
        "normalisation": asdict(model.norm),
        **network.to_json(model.layout, model.theta),
        "g_sign": sign,
        "g_typical": float(np.median(np.abs(g))),
        "training": meta,
    }


def write_json(path: Path, data: dict) -> None:
    write_text(path, json.dumps(data, indent=1, sort_keys=False) + "\n")
