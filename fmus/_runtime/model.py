"""The contract between a pure model and the FMI face: no FMI in here."""

import math
from collections.abc import Callable, Mapping
from operator import attrgetter
from typing import Any, ClassVar


class ModelError(RuntimeError):
    """A step the model refuses to take; its state is unchanged when this is raised."""


class Model:
    """Base of every model: parameters at construction, `step(inputs, dt) -> outputs`.

    `step(inputs, 0.0)` computes the outputs of the present state without advancing it
    (used at the end of initialisation). Every attribute named in `state_fields` is the
    model's complete internal state: `get_state`/`set_state` copy exactly those, so an FMU
    rollback reproduces a run bit for bit. Values must be JSON-representable (floats, ints,
    strings, lists, dicts) because FMU states are serialised as JSON.
    """

    state_fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: Mapping[str, Any], log: Callable[[str], None] | None = None) -> None:
        self.params = dict(params)
        self._log = log
        self.reset()

    def warn(self, message: str) -> None:
        if self._log is not None:
            self._log(message)

    def reset(self) -> None:
        raise NotImplementedError

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        raise NotImplementedError

    def get_state(self) -> dict[str, Any]:
        return {name: _copy(getattr(self, name)) for name in self.state_fields}

    def set_state(self, state: Mapping[str, Any]) -> None:
        for name in self.state_fields:
            setattr(self, name, _copy(state[name]))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        fields = cls.state_fields
        getter = attrgetter(*fields) if len(fields) > 1 else None
        cls._state_values = staticmethod(  # every state field at once, as a tuple
            getter or (lambda model: tuple(getattr(model, name) for name in fields))
        )

    def snapshot(self) -> Any:
        """A copy to roll a refused step back to (taken before every step, so cheap: the
        values themselves, copied only if one is a container); models whose containers
        are large override it."""
        values = self._state_values(self)
        for value in values:
            if type(value) not in _ATOMS:
                return tuple(_copy(v) for v in values)
        return values

    def restore(self, snapshot: Any) -> None:
        for name, value in zip(self.state_fields, snapshot, strict=True):
            setattr(self, name, value)


_ATOMS = (float, int, bool, str, type(None))


def _copy(value: Any) -> Any:
    if type(value) in _ATOMS:  # the common case first: a step's state is mostly floats
        return value
    if isinstance(value, list | tuple):
        return [_copy(v) for v in value]
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return value


def all_finite(values: Mapping[str, float]) -> str | None:
    """The name of the first non-finite value, or None."""
    try:  # one C loop: a sum of finite floats is finite unless it overflows
        if math.isfinite(sum(values.values())):
            return None
    except TypeError:  # a string output: look at each
        pass
    for name, value in values.items():
        if isinstance(value, float) and not math.isfinite(value):
            return name
    return None
