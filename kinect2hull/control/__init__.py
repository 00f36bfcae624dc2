"""Velocity controllers, one interface: `step(params, state, inputs) -> (outputs, state)`.

- `sliding`: the sliding filter (seed ch. 3, REFERENCE §7), exact active-set QP (`qp`).
- `spring_damper`: virtual spring-damper admittance baseline.
- `servo`: MoveIt Servo's scaling rules baseline.

`CONTROLLERS` maps a name to (module, params class); `make_params(name, model)` builds
default params for a robot model.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from ..errors import ConfigError
from . import servo, sliding, spring_damper
from .interface import (
    ControlInputs,
    ControlOutputs,
    Environment,
    HalfSpace,
    VirtualZone,
    half_spaces,
    table,
    upright_zone,
)

CONTROLLERS: dict[str, tuple[ModuleType, type]] = {
    "sliding": (sliding, sliding.SlidingParams),
    "spring-damper": (spring_damper, spring_damper.SpringDamperParams),
    "servo": (servo, servo.ServoParams),
}

__all__ = [
    "CONTROLLERS",
    "ControlInputs",
    "ControlOutputs",
    "Environment",
    "HalfSpace",
    "half_spaces",
    "VirtualZone",
    "controller",
    "make_params",
    "table",
    "upright_zone",
]


def controller(name: str) -> ModuleType:
    """The module (with `step`, `initial_state`) of controller `name`."""
    if name not in CONTROLLERS:
        raise ConfigError(
            f"controller: unknown {name!r} (known: {', '.join(CONTROLLERS)})"
        )
    return CONTROLLERS[name][0]


def make_params(name: str, model: Any, config: Any = None) -> Any:
    """Params of controller `name` for `model` (default config unless given)."""
    controller(name)
    cls = CONTROLLERS[name][1]
    return cls(model) if config is None else cls(model, config)
