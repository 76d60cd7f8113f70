"""Where the shipped configuration lives, and how it is read.

The YAML files in the repository's `config/` folder are installed by setup.py into
`share/ssrl_ros/config` (pip or colcon). They are looked up, in order, in `$SSRL_CONFIG_DIR`,
the source tree next to this package (editable installs, tests), the ament index (colcon
workspaces, ROS installs) and `<prefix>/share/ssrl_ros/config` (pip).
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError

PACKAGE = "ssrl_ros"


def _candidates() -> list[Path]:
    found: list[Path] = []
    env = os.environ.get("SSRL_CONFIG_DIR")
    if env:
        found.append(Path(env))
    here = Path(__file__).resolve().parent
    found.append(here.parent / "config")
    # colcon layout: install/ssrl_ros/lib/pythonX.Y/site-packages/ssrl_ros -> install/ssrl_ros/share
    for parent in here.parents:
        found.append(parent / "share" / PACKAGE / "config")
        if len(found) > 8:
            break
    try:
        from ament_index_python.packages import get_package_share_directory

        found.append(Path(get_package_share_directory(PACKAGE)) / "config")
    except Exception:  # noqa: BLE001 - no ament index, or the package is not in it
        pass
    found.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    return found


@functools.lru_cache(maxsize=None)
def config_dir() -> Path:
    """The first folder that holds the shipped configuration."""
    for path in _candidates():
        if (path / "puma560.yaml").is_file():
            return path
    raise ConfigError(
        "cannot find the ssrl_ros config folder (looked for puma560.yaml in: "
        + ", ".join(str(p) for p in _candidates())
        + "); set SSRL_CONFIG_DIR"
    )


@functools.lru_cache(maxsize=None)
def load_yaml(name: str) -> dict[str, Any]:
    """Read one shipped YAML file (cached; callers must not mutate the result)."""
    path = config_dir() / name
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data
