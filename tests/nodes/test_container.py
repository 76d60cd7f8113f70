"""container: several nodes in one process. The composed recorder's recordings are checked in
test_recording.py (bringup --record runs it in the reward node's process)."""

import subprocess
import sys

import pytest

from ssrl_ros.nodes.container import NODES, node_factory, node_names, parse_nodes

from .conftest import REPO


def container(*args):
    return subprocess.run([sys.executable, "-m", "ssrl_ros.nodes.container", *args],
                          capture_output=True, text=True, timeout=60, cwd=REPO)


def test_every_node_has_a_factory():
    from rclpy.node import Node

    for name in NODES:
        assert issubclass(node_factory(name), Node)


@pytest.mark.parametrize("names, reason", [([], "at least one node"),
                                           (["reward", "planner"], "unknown node 'planner'"),
                                           (["reward", "reward"], "only once")])
def test_bad_node_lists_are_rejected_with_a_reason(names, reason):
    with pytest.raises(ValueError, match=reason):
        parse_nodes(names)
    out = container(*names, "--ros-args", "-p", "kind:=6x6")
    assert out.returncode == 2 and reason in out.stderr and "Traceback" not in out.stderr


def test_ros_arguments_are_not_node_names():
    argv = ["container", "reward", "recorder", "--ros-args", "-p", "recorder:output:=x.mcap",
            "-r", "__ns:=/a", "--", "learner"]
    assert node_names(argv) == ["reward", "recorder", "learner"]
    out = container("--help", "--ros-args", "-p", "recorder:output:=x.mcap")
    assert out.returncode == 0 and "usage: container NODE" in out.stdout
