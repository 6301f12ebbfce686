"""Typed parameter schemas shared by every node and by the in-process runner.

A node lists its parameters once as a tuple of :class:`Param`; the same schema
declares them on an rclpy node (type, default, description, range) and
validates a plain dict read from ``params/*.yaml`` for in-process use, so a
node and the lockstep runner can never disagree about a value. Every failure
raises :class:`ParameterError` with a message naming ``node.key``.

This module has no rclpy import at module level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

PARAMS_DIR_ENV = "BRUCE_PARAMS_DIR"
COMMON_FILE = "common.yaml"  # graph-wide parameters (a ROS 2 "/**" wildcard section) beside the node files

_KINDS = ("float", "int", "bool", "str", "float_array", "int_array", "str_array")


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class Param:
    name: str
    kind: str  # one of _KINDS
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None
    length: int | None = None  # arrays: required length
    shared: bool = False  # one value for the whole graph, in params/common.yaml (not in the node's file)

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"{self.name}: unknown kind {self.kind!r}")

    def check(self, node: str, value: Any) -> Any:
        """Return the value converted to its kind, or raise ParameterError."""
        key = f"{node}.{self.name}"
        kind = self.kind
        if kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{key}: expected a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f"{key}: must be finite, got {value!r}")
            self._range(key, value)
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"{key}: expected an integer, got {value!r}")
            self._range(key, value)
        elif kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(f"{key}: expected true/false, got {value!r}")
        elif kind == "str":
            if not isinstance(value, str):
                raise ParameterError(f"{key}: expected a string, got {value!r}")
        elif kind == "float_array":
            if not isinstance(value, (list, tuple)) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
            ):
                raise ParameterError(f"{key}: expected a list of numbers, got {value!r}")
            value = [float(v) for v in value]
            if not all(math.isfinite(v) for v in value):
                raise ParameterError(f"{key}: all values must be finite, got {value!r}")
            if self.length is not None and len(value) != self.length:
                raise ParameterError(f"{key}: expected {self.length} values, got {len(value)}")
            for v in value:
                self._range(key, v)
        elif kind == "int_array":
            if not isinstance(value, (list, tuple)) or not all(
                isinstance(v, int) and not isinstance(v, bool) for v in value
            ):
                raise ParameterError(f"{key}: expected a list of integers, got {value!r}")
            value = [int(v) for v in value]
            if self.length is not None and len(value) != self.length:
                raise ParameterError(f"{key}: expected {self.length} values, got {len(value)}")
            for v in value:
                self._range(key, v)
        elif kind == "str_array":
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise ParameterError(f"{key}: expected a list of strings, got {value!r}")
            value = list(value)
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"{key}: {value!r} is not one of {list(self.choices)}")
        return value

    def _range(self, key: str, value: float) -> None:
        if self.min is not None and value < self.min:
            raise ParameterError(f"{key}: {value!r} is below the minimum {self.min!r}")
        if self.max is not None and value > self.max:
            raise ParameterError(f"{key}: {value!r} is above the maximum {self.max!r}")


def resolve(node: str, schema: Sequence[Param], values: Mapping[str, Any],
            require_all: bool = True) -> dict[str, Any]:
    """Validate ``values`` against ``schema``; unknown keys and (if require_all)
    missing keys are errors. Returns a complete dict of checked values."""
    known = {p.name for p in schema}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError(f"{node}.{unknown[0]}: unknown parameter (known: {sorted(known)})")
    out = {}
    for p in schema:
        if p.name in values:
            out[p.name] = p.check(node, values[p.name])
        elif require_all and not p.shared:
            raise ParameterError(f"{node}.{p.name}: missing from the parameter file")
        else:
            out[p.name] = p.check(node, p.default)
    return out


def default_params_dir() -> Path:
    """params/ of the source tree (the packages are installed editable)."""
    import os

    env = os.environ.get(PARAMS_DIR_ENV)
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "params"


def load_params_file(path: str | Path, node: str) -> dict[str, Any]:
    """The ``node: ros__parameters:`` mapping of a ROS 2 parameter YAML file."""
    path = Path(path)
    with open(path) as fh:
        doc = yaml.safe_load(fh) or {}
    for key in (node, f"/{node}", "/**"):
        if key in doc:
            section = doc[key] or {}
            if "ros__parameters" not in section:
                raise ParameterError(f"{path}: section {key!r} has no ros__parameters")
            return dict(section["ros__parameters"] or {})
    raise ParameterError(f"{path}: no section for node {node!r}")


def load_node_params(node: str, schema: Sequence[Param], path: str | Path | None = None,
                     overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """In-process equivalent of a node start-up: the graph-wide values of ``common.yaml`` beside the
    node's file (as a launch passes both files), the node's file, then overrides; validated."""
    path = Path(path) if path else default_params_dir() / f"{node.removeprefix('bruce_')}.yaml"
    values = {}
    shared = {p.name for p in schema if p.shared}
    common = path.parent / COMMON_FILE
    if shared and common.exists():
        values.update({k: v for k, v in load_params_file(common, "/**").items() if k in shared})
    values.update(load_params_file(path, node))
    values.update(overrides or {})
    return resolve(node, schema, values, require_all=True)


# Graph-wide parameters (declared by every node that uses them, one value in params/common.yaml).
CONTROL_RATE = Param("control_rate_hz", "float", 500.0, "the control loop's rate: sensors published, the state "
                     "estimated and torques commanded once per period [Hz] (the paper: 500)", min=50.0, max=2000.0,
                     shared=True)
SHARED_PARAMS = (CONTROL_RATE,)


# rclpy side ---------------------------------------------------------------
def declare_and_load(node, schema: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on an rclpy node (typed, with
    default, description and range) and return the validated values.

    When the node was started with parameter overrides (a params file), every
    key must be given there; a node started bare runs on the defaults."""
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        ParameterType,
    )

    types = {
        "float": ParameterType.PARAMETER_DOUBLE,
        "int": ParameterType.PARAMETER_INTEGER,
        "bool": ParameterType.PARAMETER_BOOL,
        "str": ParameterType.PARAMETER_STRING,
        "float_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
        "int_array": ParameterType.PARAMETER_INTEGER_ARRAY,
        "str_array": ParameterType.PARAMETER_STRING_ARRAY,
    }
    name = node.get_name()
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    given = {k for k in overrides if k != "use_sim_time"}
    values = {}
    for p in schema:
        desc = ParameterDescriptor(description=p.description, type=types[p.kind])
        if p.kind == "float" and p.min is not None and p.max is not None:
            desc.floating_point_range = [FloatingPointRange(from_value=float(p.min), to_value=float(p.max))]
        if p.kind == "int" and p.min is not None and p.max is not None:
            desc.integer_range = [IntegerRange(from_value=int(p.min), to_value=int(p.max), step=1)]
        default = p.default
        try:
            param = node.declare_parameter(p.name, default, desc)
        except Exception as exc:  # wrong type in the file, out of the declared range
            raise ParameterError(f"{name}.{p.name}: {exc}") from exc
        values[p.name] = param.value
    return resolve(name, schema, {k: v for k, v in values.items()
                                  if k in given or not given}, require_all=bool(given))
