"""The companion-form model in numpy: y(k+d) = f(x) + g(x) u(k+1), f and g one-hidden-layer
tanh networks with a linear output, on normalised values.

Parameters are one flat vector, f's then g's, each network as W1 (row-major, hidden x
inputs), b1, W2, b2, the layout the weight file stores (`to_json` / `from_json`). The
analytic Jacobian of the residuals feeds Levenberg-Marquardt.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Layout:
    n_in: int
    hidden: int = 5

    @property
    def per_network(self) -> int:
        return self.hidden * self.n_in + 2 * self.hidden + 1

    @property
    def size(self) -> int:
        return 2 * self.per_network

    def split(self, theta: np.ndarray):
        """((W1, b1, W2, b2) of f, the same of g) as views of `theta`."""
        h, n = self.hidden, self.n_in
        nets = []
        for start in (0, self.per_network):
            p = theta[start : start + self.per_network]
            nets.append((p[: h * n].reshape(h, n), p[h * n : h * n + h], p[h * n + h : -1], p[-1]))
        return nets

    def initial(self, rng: np.random.Generator) -> np.ndarray:
        """Seeded small random weights (inputs are normalised to about [-1, 1])."""
        theta = np.empty(self.size)
        for w1, b1, w2, _ in self.split(theta):
            w1[:] = rng.normal(0.0, 1.0 / np.sqrt(self.n_in), w1.shape)
            b1[:] = rng.normal(0.0, 0.5, b1.shape)
            w2[:] = rng.normal(0.0, 0.3, w2.shape)
        theta[self.per_network - 1] = 0.0
        theta[-1] = 0.0
        return theta


def _hidden(net, x):
    w1, b1, _, _ = net
    return np.tanh(x @ w1.T + b1)


def evaluate(layout: Layout, theta: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f(x) and g(x) for the rows of x (normalised units)."""
    out = []
    for net in layout.split(theta):
        out.append(_hidden(net, x) @ net[2] + net[3])
    return out[0], out[1]


def residuals(layout, theta, x, u_next, target) -> np.ndarray:
    f, g = evaluate(layout, theta, x)
    return f + g * u_next - target


def jacobian(layout, theta, x, u_next) -> np.ndarray:
    """d residuals / d theta, one row per example."""
    n, h = len(x), layout.hidden
    jac = np.empty((n, layout.size))
    for index, net in enumerate(layout.split(theta)):
        mult = np.ones(n) if index == 0 else u_next  # g enters the residual as g * u(k+1)
        hid = _hidden(net, x)
        back = (1.0 - hid**2) * net[2] * mult[:, None]  # d residual / d pre-activation
        block = jac[:, index * layout.per_network : (index + 1) * layout.per_network]
        block[:, : h * layout.n_in] = (back[:, :, None] * x[:, None, :]).reshape(n, -1)
        block[:, h * layout.n_in : h * layout.n_in + h] = back
        block[:, h * layout.n_in + h : -1] = hid * mult[:, None]
        block[:, -1] = mult
    return jac


def to_json(layout: Layout, theta: np.ndarray) -> dict:
    names = ("f", "g")
    return {
        name: {
            "W1": [[float(v) for v in row] for row in w1],
            "b1": [float(v) for v in b1],
            "W2": [float(v) for v in w2],
            "b2": float(b2),
        }
        for name, (w1, b1, w2, b2) in zip(names, layout.split(theta), strict=True)
    }


def from_json(data: dict) -> tuple[Layout, np.ndarray]:
    w1 = np.asarray(data["f"]["W1"], dtype=float)
    layout = Layout(n_in=w1.shape[1], hidden=w1.shape[0])
    parts = []
    for name in ("f", "g"):
        net = data[name]
        parts += [
            np.asarray(net["W1"], dtype=float).ravel(),
            np.asarray(net["b1"], dtype=float),
            np.asarray(net["W2"], dtype=float),
            [float(net["b2"])],
        ]
    return layout, np.concatenate(parts)
