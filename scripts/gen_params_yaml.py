"""Write params/<node>.yaml from a node's schema defaults (keeps the files and the schemas in step).

Usage: python scripts/gen_params_yaml.py estimator wbc ... common   (the existing values are replaced by the
defaults; "common" writes params/common.yaml, the graph-wide parameters)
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


def main(names) -> None:
    for name in names:
        if name == "common":
            continue
        module, attr = SCHEMAS[name]
        mod = importlib.import_module(module)
        schema = getattr(mod, attr)
        node = mod.SENSOR_NODE_NAME if attr == "SENSOR_PARAMS" else mod.NODE_NAME
        lines = [f"# {node}: generated from {module}.{attr} by scripts/gen_params_yaml.py; edit values here.",
                 f"{node}:", "  ros__parameters:"]
        lines += [f"    {p.name}: {fmt(p.default)}  # {p.description}" for p in schema if not p.shared]
        (PARAMS / f"{name}.yaml").write_text("\n".join(lines) + "\n")
        print(f"wrote params/{name}.yaml")
    if "common" in names or not names:
        write_common()


def write_common() -> None:
    from bruce_common.params import COMMON_FILE, SHARED_PARAMS

    lines = ["# Graph-wide parameters: generated from bruce_common.params.SHARED_PARAMS by "
             "scripts/gen_params_yaml.py; edit values here.",
             "# Every node that declares one of them reads it from here (a ROS 2 wildcard section): "
             "launch with --params-file common.yaml --params-file <node>.yaml.", "/**:", "  ros__parameters:"]
    lines += [f"    {p.name}: {fmt(p.default)}  # {p.description}" for p in SHARED_PARAMS]
    (PARAMS / COMMON_FILE).write_text("\n".join(lines) + "\n")
    print(f"wrote params/{COMMON_FILE}")


if __name__ == "__main__":
    main(sys.argv[1:])
