"""Write params/<node>.yaml from a node's schema defaults (keeps the files and the schemas in step).

Usage: python scripts/gen_params_yaml.py estimator wbc ... common   (the existing values are replaced by the
defaults; "common" writes params/common.yaml, the graph-wide parameters)

A dotted name (``tasks.torso.kp``) is written nested, as ROS 2 parameter files group names (rcl reads the nested
maps back as the dotted name; so does bruce_common.params.load_params_file):

    tasks:
      torso:
        kp: [500.0, 500.0, 200.0]  # ...
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

PARAMS = Path(__file__).resolve().parents[1] / "params"
SCHEMAS = {"sim": ("bruce_sim.config", "SIM_PARAMS"), "estimator": ("bruce_estimator.config", "ESTIMATOR_PARAMS"),
           "planner": ("bruce_planner.config", "PLANNER_PARAMS"), "wbc": ("bruce_wbc.config", "WBC_PARAMS"),
           "bear_driver": ("bruce_bear_driver.config", "DRIVER_PARAMS"),
           "sensor_board": ("bruce_bear_driver.config", "SENSOR_PARAMS"),
           "state_publisher": ("bruce_viz.config", "STATE_PUBLISHER_PARAMS")}


def fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        r = repr(v)
        return r.replace("e-", ".0e-") if "e" in r and "." not in r else r  # YAML 1.1 needs the dot
    if isinstance(v, list):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    return str(v)


def param_lines(params, indent: int = 4) -> list[str]:
    """``key: value  # description`` lines, dotted names as nested maps (each group where its first name is)."""
    tree: dict = {}
    for p in params:
        *groups, leaf = p.name.split(".")
        node = tree
        for i, g in enumerate(groups):
            node = node.setdefault(g, {})
            if not isinstance(node, dict):
                raise ValueError(f"{p.name}: {'.'.join(groups[:i + 1])} is a parameter and a group")
        if leaf in node:
            raise ValueError(f"{p.name}: a parameter and a group, or declared twice")
        node[leaf] = p
    lines: list[str] = []

    def emit(node: dict, depth: int) -> None:
        pad = " " * (indent + 2 * depth)
        for key, item in node.items():
            if isinstance(item, dict):
                lines.append(f"{pad}{key}:")
                emit(item, depth + 1)
            else:
                lines.append(f"{pad}{key}: {fmt(item.default)}  # {item.description}")

    emit(tree, 0)
    return lines


def render(name: str) -> str:
    """The text of params/<name>.yaml at the schema's defaults."""
    module, attr = SCHEMAS[name]
    mod = importlib.import_module(module)
    schema = getattr(mod, attr)
    node = mod.SENSOR_NODE_NAME if attr == "SENSOR_PARAMS" else mod.NODE_NAME
    lines = [f"# {node}: generated from {module}.{attr} by scripts/gen_params_yaml.py; edit values here.",
             f"{node}:", "  ros__parameters:"]
    lines += param_lines([p for p in schema if not p.shared])
    return "\n".join(lines) + "\n"


def render_common() -> str:
    """The text of params/common.yaml at the defaults of the graph-wide parameters."""
    from bruce_common.params import SHARED_PARAMS

    lines = ["# Graph-wide parameters: generated from bruce_common.params.SHARED_PARAMS by "
             "scripts/gen_params_yaml.py; edit values here.",
             "# Every node that declares one of them reads it from here (a ROS 2 wildcard section): "
             "launch with --params-file common.yaml --params-file <node>.yaml.", "/**:", "  ros__parameters:"]
    lines += param_lines(SHARED_PARAMS)
    return "\n".join(lines) + "\n"


def main(names) -> None:
    from bruce_common.params import COMMON_FILE

    for name in names:
        if name == "common":
            continue
        (PARAMS / f"{name}.yaml").write_text(render(name))
        print(f"wrote params/{name}.yaml")
    if "common" in names or not names:
        (PARAMS / COMMON_FILE).write_text(render_common())
        print(f"wrote params/{COMMON_FILE}")


if __name__ == "__main__":
    main(sys.argv[1:])
