"""Full ROS 2 message definitions as rosbag2 stores them in MCAP schemas (encoding `ros2msg`).

The root type's .msg text, then for each dependency (depth first, each once):
"\\n" + 80 '=' + "\\nMSG: pkg/Type\\n" + its .msg text. The .msg files are read from the
installed interface packages through the ament index (`<prefix>/share/<pkg>/msg/<Type>.msg`).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

from ..errors import ConfigError

SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring", "time", "duration"}


def _prefixes() -> list[Path]:
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    paths.append(Path(sys.prefix))
    return paths


def msg_file(pkg: str, name: str) -> Path:
    for prefix in _prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise ConfigError(f"no message definition for {pkg}/msg/{name} in the ament index "
                      f"({', '.join(map(str, _prefixes()))})")


def _dependencies(pkg: str, text: str) -> list[tuple[str, str]]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]  # constants are primitives, skipped below
        base = re.sub(r"\[.*\]$", "", field_type)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES or base.split("<")[0] in PRIMITIVES:
            continue
        if "/" in base:
            dep_pkg, dep_name = base.split("/")[0], base.split("/")[-1]
        else:
            dep_pkg, dep_name = pkg, base
        deps.append((dep_pkg, dep_name))
    return deps


def full_definition(type_name: str) -> str:
    """The rosbag2 schema text of e.g. 'sensor_msgs/msg/JointState'."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ConfigError(f"expected a type name like pkg/msg/Type, got '{type_name}'")
    root_pkg, _, root = parts
    root_text = msg_file(root_pkg, root).read_text(encoding="utf-8")
    out = [root_text]
    seen = {(root_pkg, root)}

    def visit(pkg: str, text: str) -> None:
        for dep in _dependencies(pkg, text):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = msg_file(*dep).read_text(encoding="utf-8")
            out.append(f"\n{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{dep_text}")
            visit(dep[0], dep_text)

    visit(root_pkg, root_text)
    return "".join(out)
