"""The package's declared dependencies: package.xml (rosdep keys) lists what requirements.txt
and requirements-dev.txt (pip) list, and the constraints of the oldest versions name only
required packages."""

import re
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# pip name -> rosdep key
ROSDEP = {"numpy": "python3-numpy", "scipy": "python3-scipy",
          "matplotlib": "python3-matplotlib", "pyyaml": "python3-yaml",
          "numba": "python3-numba", "llvmlite": "python3-llvmlite",
          "scikit-posthocs": "python3-scikit-posthocs-pip",
          "mcap": "python3-mcap-pip", "zstandard": "python3-zstandard",
          "mcap-ros2-support": "python3-mcap-ros2-support-pip", "tqdm": "python3-tqdm",
          "distributed": "python3-distributed", "bokeh": "python3-bokeh-pip",
          "pytest": "python3-pytest", "hypothesis": "python3-hypothesis", "ruff": "ruff-pip",
          "yourdfpy": "python3-yourdfpy-pip", "rosbags": "python3-rosbags-pip",
          "foxglove-sdk": "python3-foxglove-sdk-pip", "websockets": "python3-websockets",
          "psutil": "python3-psutil", "pytest-xdist": "python3-pytest-xdist"}


def requirements(name: str) -> list[str]:
    lines = (ROOT / name).read_text().splitlines()
    return [re.split(r"[<>=!~ ]", line.strip())[0].lower() for line in lines
            if line.strip() and not line.startswith("#")]


def test_package_xml_depends_on_every_requirement():
    root = ET.parse(ROOT / "package.xml").getroot()
    exec_deps = {e.text for e in root.iter("exec_depend")}
    test_deps = {e.text for e in root.iter("test_depend")}
    assert {ROSDEP[r] for r in requirements("requirements.txt")} == \
        {d for d in exec_deps if d.startswith("python3-")}
    assert {ROSDEP[r] for r in requirements("requirements-dev.txt")} == test_deps


def test_the_oldest_constraints_are_requirements():
    assert set(requirements("constraints-oldest.txt")) <= set(requirements("requirements.txt"))
