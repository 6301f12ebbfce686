"""ROS 2 message types by name, without rclpy: the class of ``pkg/msg/Type``, its installed .msg text and the
ros2msg schema (the type's definition and every dependency) that MCAP bags and the Foxglove bridge carry."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def _share_dir(pkg: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(pkg))


def msg_text(type_name: str) -> str:
    """The .msg text of ``pkg/msg/Type`` (installed under share/pkg/msg/)."""
    pkg, _, name = type_name.split("/")
    return (_share_dir(pkg) / "msg" / f"{name}.msg").read_text()


def _field_types(text: str, pkg: str) -> list[str]:
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0] or (len(line.split()) > 2 and line.split()[2].startswith("=")):
            continue
        typ = re.sub(r"\[.*\]$", "", line.split()[0])
        typ = re.sub(r"<=\d+$", "", typ)
        if typ in PRIMITIVES:
            continue
        if typ == "Header":
            typ = "std_msgs/Header"
        if "/" not in typ:
            typ = f"{pkg}/{typ}"
        p, n = typ.split("/")[0], typ.split("/")[-1]
        out.append(f"{p}/msg/{n}")
    return out


def schema_text(type_name: str) -> str:
    """ros2msg schema: the type's .msg, then every dependency (depth first, once) after a
    line of 80 '=' and ``MSG: pkg/Type``."""
    seen, order = {type_name}, []

    def visit(t):
        for dep in _field_types(msg_text(t), t.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                order.append(dep)
                visit(dep)

    visit(type_name)
    parts = [msg_text(type_name).rstrip("\n")]
    for dep in order:
        pkg, _, name = dep.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    import json

    pkg, _, name = type_name.split("/")
    try:
        data = json.loads((_share_dir(pkg) / "msg" / f"{name}.json").read_text())
    except (OSError, ValueError):
        return ""
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == type_name:
            return entry.get("hash_string", "")
    return ""


def message_class(type_name: str):
    pkg, sub, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)
