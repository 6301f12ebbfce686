"""Typed parameter schemas shared by every node and by the in-process runner.

A node lists its parameters once as a :class:`Schema` (a tuple of :class:`Param`, with the relations between
them, :class:`Ordered`); the same schema declares them on an rclpy node (type, default, description, range) and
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
        if value is None and kind.endswith("_array"):
            value = []  # rclpy reads an empty array parameter back as None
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


@dataclass(frozen=True)
class Ordered:
    """Cross-field rule: the values of ``keys`` must not decrease in the order given (``strict``: must increase),
    e.g. Ordered(("t_min", "t_nom", "t_max")); arrays of one length element by element."""

    keys: tuple
    strict: bool = False

    def check(self, node: str, values: Mapping[str, Any]) -> None:
        rel = "<" if self.strict else "<="
        for lo, hi in zip(self.keys, self.keys[1:]):
            a, b = values[lo], values[hi]
            pairs = [("", a, b)] if not isinstance(a, (list, tuple)) else [
                (f"[{i}]", x, y) for i, (x, y) in enumerate(zip(a, b))]
            for idx, x, y in pairs:
                if x > y or (self.strict and x == y):
                    raise ParameterError(f"{node}.{lo}{idx}: {x!r} must be {rel} {node}.{hi}{idx} ({y!r})")


class Schema(tuple):
    """A node's parameters (a tuple of Param, iterated as before) and the relations between them, checked after
    each value is: ``Schema(params, relations=(Ordered(...), ...))``."""

    def __new__(cls, params=(), relations=()):
        obj = super().__new__(cls, params)
        names = {p.name for p in obj}
        for r in relations:
            missing = [k for k in r.keys if k not in names]
            if missing:
                raise ValueError(f"relation {r} names unknown parameters {missing}")
        obj.relations = tuple(relations)
        return obj


class ParamValues(dict):
    """A node's validated parameters, read-only: ``p["fall_tilt"]`` as before, or ``p.fall_tilt``. A grouped name
    (``tasks.torso.kp``, a nested map in the YAML file) is a key of the dict as it is and an attribute of its
    group: ``p.tasks.torso.kp``, ``p.group("tasks.torso")`` (a read-only ParamValues of ``kp``, ``kd``, ``w``). A
    misspelt name is an AttributeError naming ``node.key`` in full; writing is a TypeError (a changed value is a
    new set: ``p.replace(key=value)``, or ``p.replace({"tasks.torso.kp": value})``, validated again). A dict of
    the full names for everything that reads one (json, ``**p``)."""

    def __init__(self, node: str, values: Mapping[str, Any], schema: Sequence[Param] = (), prefix: str = ""):
        super().__init__(values)
        attrs, groups = {}, {}
        for key, value in self.items():
            head, dot, rest = key.partition(".")
            if dot:
                groups.setdefault(head, {})[rest] = value
            else:
                attrs[head] = value
        for name in (*attrs, *groups):
            if name in attrs and name in groups:
                raise ValueError(f"{node}.{prefix}{name}: both a parameter and a group of parameters")
            if hasattr(ParamValues, name) or name in _VALUES_ATTRS:
                raise ValueError(f"{node}.{prefix}{name}: a parameter name may not be an attribute of ParamValues")
        attrs.update({g: ParamValues(node, sub, (), f"{prefix}{g}.") for g, sub in groups.items()})
        # plain attributes (not a __getattr__ per read: the controller's tick reads some)
        self.__dict__.update(attrs, node=node, schema=schema, prefix=prefix)

    def __getattr__(self, key: str) -> Any:  # only for a name that is neither a parameter nor a group
        where = f"{self.__dict__.get('node', '?')}.{self.__dict__.get('prefix', '')}"
        raise AttributeError(f"{where}{key}: no such parameter")

    def group(self, name: str) -> ParamValues:
        """The group of parameters ``name`` (dotted: ``group("tasks.torso")`` is ``p.tasks.torso``)."""
        g = self
        for part in name.split("."):
            g = getattr(g, part)
        if not isinstance(g, ParamValues):
            raise AttributeError(f"{self.node}.{self.prefix}{name}: a parameter, not a group")
        return g

    def _read_only(self, *_a, **_k):
        where = f"{self.node}.{self.prefix[:-1]}" if self.prefix else self.node
        raise TypeError(f"the parameters of {where} are read-only: use .replace(key=value) on the whole set")

    __setitem__ = __delitem__ = __setattr__ = __delattr__ = _read_only
    clear = pop = popitem = setdefault = update = __ior__ = _read_only

    def replace(self, changes: Mapping[str, Any] | None = None, /, **kw) -> ParamValues:
        """A new set with ``changes`` (full names, dotted ones too) and ``kw``, checked against the schema (values,
        ranges, relations) when it has one."""
        if self.prefix:
            raise TypeError(f"{self.node}.{self.prefix[:-1]} is a group: replace on the whole set, "
                            f"p.replace({{'{self.prefix}<key>': value}})")
        values = {**self, **(changes or {}), **kw}
        return resolve(self.node, self.schema, values) if self.schema else ParamValues(self.node, values)

    def __reduce__(self):  # pickling (sweeps send parameters to workers) rebuilds it without writing into it
        return ParamValues, (self.node, dict(self), self.schema, self.prefix)

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


_VALUES_ATTRS = ("node", "schema", "prefix")  # ParamValues' own attributes beside the parameters


def flatten(tree: Mapping[Any, Any], where: str = "", prefix: str = "") -> dict[str, Any]:
    """The nested maps of a ``ros__parameters`` section as dotted names, as rcl reads them:
    ``{"tasks": {"torso": {"kp": v}}}`` -> ``{"tasks.torso.kp": v}`` (a dotted key in the file is kept as it is).
    A name given twice is a ParameterError naming ``where`` + the name."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        items = flatten(value, where, f"{name}.") if isinstance(value, Mapping) else {name: value}
        for k, v in items.items():
            if k in out:
                raise ParameterError(f"{where}{k}: given twice")
            out[k] = v
    return out


def resolve(node: str, schema: Sequence[Param], values: Mapping[str, Any],
            require_all: bool = False) -> ParamValues:
    """Validate ``values`` against ``schema``: an unknown key is an error naming it; a missing one takes its
    default (or, with ``require_all``, is an error too). Returns a complete dict of checked values."""
    known = {p.name for p in schema}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError(f"{node}.{unknown[0]}: unknown parameter ({_known(unknown[0], known)})")
    out = {}
    for p in schema:
        if p.name in values:
            out[p.name] = p.check(node, values[p.name])
        elif require_all and not p.shared:
            raise ParameterError(f"{node}.{p.name}: missing from the parameter file")
        else:
            out[p.name] = p.check(node, p.default)
    for rel in getattr(schema, "relations", ()):
        rel.check(node, out)
    return ParamValues(node, out, schema)


def _known(key: str, known: set) -> str:
    """The names beside an unknown ``key``: those of its group when it has one, else all."""
    group = key.rpartition(".")[0]
    while group:
        near = sorted(k for k in known if k.startswith(group + "."))
        if near:
            return f"known in {group}: {near}"
        group = group.rpartition(".")[0]
    return f"known: {sorted(known)}"


def default_params_dir() -> Path:
    """params/ of the source tree (the packages are installed editable)."""
    import os

    env = os.environ.get(PARAMS_DIR_ENV)
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "params"


def load_params_file(path: str | Path, node: str) -> dict[str, Any]:
    """The ``node: ros__parameters:`` mapping of a ROS 2 parameter YAML file, nested maps as dotted names."""
    path = Path(path)
    with open(path) as fh:
        doc = yaml.safe_load(fh) or {}
    for key in (node, f"/{node}", "/**"):
        if key in doc:
            section = doc[key] or {}
            if "ros__parameters" not in section:
                raise ParameterError(f"{path}: section {key!r} has no ros__parameters")
            if not isinstance(section["ros__parameters"] or {}, dict):
                raise ParameterError(f"{path}: section {key!r}: ros__parameters is not a map")
            return flatten(section["ros__parameters"] or {}, f"{path}: {node}.")
    raise ParameterError(f"{path}: no section for node {node!r}")


def load_node_params(node: str, schema: Sequence[Param], path: str | Path | None = None,
                     overrides: Mapping[str, Any] | None = None) -> ParamValues:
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
    return resolve(node, schema, values)


# Graph-wide parameters (declared by every node that uses them, one value in params/common.yaml).
CONTROL_RATE = Param("control_rate_hz", "float", 500.0, "the control loop's rate: sensors published, the state "
                     "estimated and torques commanded once per period [Hz] (the paper: 500)", min=50.0, max=2000.0,
                     shared=True)
# the legs' reach (the planner's step box, eq. 5d; the controller's own stopping step)
STEP_LENGTH_MAX = Param("step_length_max", "float", 0.20, "reachability: |l_x| of a step in its frame [m]", min=0.0,
                        max=1.0, shared=True)
STEP_WIDTH_MIN = Param("step_width_min", "float", 0.05, "reachability: inner lateral bound of a step (the legs "
                       "never cross) [m]", min=0.0, max=1.0, shared=True)
STEP_WIDTH_MAX = Param("step_width_max", "float", 0.25, "reachability: outer lateral bound of a step [m]", min=0.0,
                       max=1.0, shared=True)
# the LIPM's pivot on the line foot: the planner's footholds and stance point, and where the WBC lands a sole
FOOTHOLD_PIVOT = Param("foothold_cop_offset", "float", 0.012, "the planner's foothold, the LIPM's pivot, lies this "
                       "far behind the sole centre along the foot (heel to toe); the planner measures the stance "
                       "point there and the WBC lands the swing sole this far ahead of the planned foothold (0 = "
                       "the sole centre, the paper's; 0.012 = where the WBC's centre of pressure sits, 1.2 cm "
                       "behind the sole centre: the zero command's forward drift of 0.056 m/s goes; docs/gait.md) [m]",
                       min=-0.05, max=0.05, shared=True)
# the drag of the stance joints' damping on the CoM, which the planner's LIPM models (bruce_common.lipm)
LIPM_DRAG = Param("lipm_drag", "float_array", [0.70, 0.553], "the drag per unit mass on the CoM along the heading "
                  "and across it, in the planner's LIPM (c'' = omega^2 (c - p) - beta c'): the stance joints' damping "
                  "around rest, joint_kd S^T S / m at the stand posture: 0.70, 0.553 (scripts/stance_drag.py) [1/s]; "
                  "0 = the paper's LIPM. With foothold_cop_offset 0.012 the walk is on the plan (vel_scale 0.94 / "
                  "0.98, offset 0.003; the paper's LIPM 1.14 / 1.26, -0.058), the push grid at >= 80 % of the "
                  "LIPM bound as often (395 of 400 walks on 10 seeds, 394), with less margin beyond (the worst "
                  "cell 1.25 N s against 1.50; docs/gait.md, session 14)",
                  min=0.0, max=5.0, length=2, shared=True)
REACH_PARAMS = (STEP_LENGTH_MAX, STEP_WIDTH_MIN, STEP_WIDTH_MAX, FOOTHOLD_PIVOT, LIPM_DRAG)
REACH_ORDER = Ordered(("step_width_min", "step_width_max"))  # for every schema that holds REACH_PARAMS
SHARED_PARAMS = (CONTROL_RATE, *REACH_PARAMS)

# Real-time hygiene of a control process (what ros2_control does for its loop): declared by the nodes that
# are a process's root (the sim, bruce-control's WBC node, the stand-alone controllers, the BEAR driver).
FIFO_PRIORITY = 50  # the control loop's SCHED_FIFO priority where it is on by default (ros2_control's default too)


def realtime_params(cpus: tuple = (), fifo: int = 0, trace: bool = False) -> tuple:
    """The real-time parameters of a process's root node, its default CPUs ``cpus`` and SCHED_FIFO priority
    ``fifo``. The graph's defaults are for the robot's 2-core computer: the robot's side (sim or BEAR driver)
    on CPU 0, bruce-control on CPU 1 (measured here, real-time graph walking at 500 Hz: sensor-to-command
    latency p99 4.7 -> 3.5 ms pinned, 2.4 ms also with the viewer on /robot_state); the sim and bruce-control
    under SCHED_FIFO (real time, 500 Hz, session 7: p99 1.6-5.2 ms and no fall in 9 runs with it, 2.3-31 ms and
    1 fall in 11 without; README *Real time on two cores*). A CPU the process may not
    use, or a priority the system refuses (no rtprio limit, no CAP_SYS_NICE), is a warning at start-up and the
    process runs unpinned or on the normal scheduler. ``trace``: the process's loop writes an event trace
    (``trace_file``: the sim and bruce-control)."""
    return (Param("cpu_affinity", "int_array", list(cpus), "pin every thread of this process to these CPUs "
                  "([] = no pinning)", min=0, max=1023),
            Param("sched_fifo_priority", "int", int(fifo), "run every thread of this process under SCHED_FIFO at "
                  "this priority (0 = the normal scheduler; needs an rtprio limit or CAP_SYS_NICE, else a warning "
                  "and the normal scheduler)", min=0, max=99),
            Param("lock_memory", "bool", False, "mlockall the process's memory at start-up (no page fault in the "
                  "loop; needs a memlock limit or CAP_IPC_LOCK, else a warning)"),
            *((Param("trace_file", "str", "", "write a wall-clock trace of the control loop's events to this .npz "
                     "at shutdown ('' = off; read by scripts/trace_latency.py)"),) if trace else ()))


REALTIME_PARAMS = realtime_params()  # unpinned


# rclpy side ---------------------------------------------------------------
def _array_type(kind: str):
    def typ():
        from rclpy.parameter import Parameter

        return {"float_array": Parameter.Type.DOUBLE_ARRAY, "int_array": Parameter.Type.INTEGER_ARRAY,
                "str_array": Parameter.Type.STRING_ARRAY}[kind]
    return typ


_PARAMETER_TYPES = {k: _array_type(k) for k in ("float_array", "int_array", "str_array")}


def declare_and_load(node, schema: Sequence[Param]) -> ParamValues:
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
    values = {}
    for p in schema:
        desc = ParameterDescriptor(description=p.description, type=types[p.kind])
        if p.kind == "float" and p.min is not None and p.max is not None:
            desc.floating_point_range = [FloatingPointRange(from_value=float(p.min), to_value=float(p.max))]
        if p.kind == "int" and p.min is not None and p.max is not None:
            desc.integer_range = [IntegerRange(from_value=int(p.min), to_value=int(p.max), step=1)]
        # an empty list says nothing of its element type (rclpy would take it for a byte array and refuse
        # the file's [0, 1]): such a parameter is declared by its type, and reads as [] when not given
        default = _PARAMETER_TYPES[p.kind]() if isinstance(p.default, list) and not p.default else p.default
        try:
            param = node.declare_parameter(p.name, default, desc)
        except Exception as exc:  # wrong type in the file, out of the declared range
            raise ParameterError(f"{name}.{p.name}: {exc}") from exc
        values[p.name] = [] if param.value is None and isinstance(p.default, list) else param.value
    return resolve(name, schema, values, require_all=True)


# what a process was started with -----------------------------------------------------------------
ALWAYS_KNOWN = {"use_sim_time"}  # rclpy's own parameters


def ros_parameter_sources(argv: Sequence[str]) -> tuple[list[Path], list[tuple[str | None, str]]]:
    """The ``--params-file`` paths and the ``-p [node:]key:=value`` overrides among ``argv``'s ROS arguments
    (after ``--ros-args``, up to ``--``), in order. No rclpy."""
    files, overrides = [], []
    in_ros, i = False, 0
    args = list(argv)
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a == "--params-file" and i + 1 < len(args):
            files.append(Path(args[i + 1]))
            i += 1
        elif in_ros and a in ("-p", "--param") and i + 1 < len(args):
            lhs = args[i + 1].split(":=", 1)[0]
            node, _, key = lhs.rpartition(":")
            overrides.append((node or None, key))
            i += 1
        i += 1
    return files, overrides


def _section_node(section: str) -> str:
    """The node a parameter-file section addresses: its last path component ('**' for a wildcard)."""
    return section.strip("/").rsplit("/", 1)[-1] or "**"


def check_parameter_sources(nodes: Mapping[str, Sequence[Param]], argv: Sequence[str]) -> None:
    """The same rule as the in-process loader, for a process about to start ``nodes`` (name -> schema):
    every parameter file must exist and parse, each of its sections must name a node of this process (or
    be a wildcard), and every key must be one a node it addresses declares; a wildcard key must be one
    that some node of the process declares, or a graph-wide one (``SHARED_PARAMS``). Raises a one-line
    ParameterError naming the file, the section or node.key."""
    known = {n: {p.name for p in schema} | ALWAYS_KNOWN for n, schema in nodes.items()}
    anywhere = set().union(*known.values()) | {p.name for p in SHARED_PARAMS}
    files, overrides = ros_parameter_sources(argv)
    for path in files:
        try:
            with open(path) as fh:
                doc = yaml.safe_load(fh)
        except OSError as exc:
            raise ParameterError(f"{path}: cannot read the parameter file ({exc.strerror})") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" (line {mark.line + 1})" if mark is not None else ""
            raise ParameterError(f"{path}: not valid YAML{where}") from None
        if doc is None:
            continue
        if not isinstance(doc, dict):
            raise ParameterError(f"{path}: expected node sections, got a {type(doc).__name__}")
        for section, body in doc.items():
            target = _section_node(str(section))
            params = (body or {}).get("ros__parameters") if isinstance(body, dict) else None
            if params is None:
                raise ParameterError(f"{path}: section {section!r} has no ros__parameters")
            if not isinstance(params, dict):
                raise ParameterError(f"{path}: section {section!r}: ros__parameters is not a map")
            params = flatten(params, f"{path}: {section}.")
            if target.endswith("*"):
                unknown = sorted(set(params) - anywhere)
                if unknown:
                    raise ParameterError(f"{path}: {section}.{unknown[0]}: no node of this process declares it")
                continue
            if target not in known:
                raise ParameterError(f"{path}: section {section!r} names no node of this process "
                                     f"(nodes: {sorted(known)})")
            unknown = sorted(set(params) - known[target])
            if unknown:
                raise ParameterError(f"{path}: {target}.{unknown[0]}: unknown parameter")
    for node, key in overrides:
        if node is None:
            if key not in anywhere:
                raise ParameterError(f"-p {key}: no node of this process declares it")
        elif _section_node(node) in known and key not in known[_section_node(node)]:
            raise ParameterError(f"-p {node}:{key}: unknown parameter of {_section_node(node)}")
