"""container: several of this package's nodes in one process, on one executor (composition).

    ros2 run ssrl_ros container reward recorder --ros-args --params-file config/params.yaml \\
        -p kind:=30x3 -p recorder:output:=run.mcap

`-p name:=value` sets a parameter of every node in the process, `-p node:name:=value` one node's.
The nodes share the process's DDS participant and executor: what one of them publishes reaches
the others in-process, and a message that several of them read crosses from another process
once. That is why `bringup --record` runs the recorder in the reward node's process: recording
then costs the graph a fraction of what a recorder process of its own costs
(docs/benchmarks.md). When a node is done (the target publisher's last trial), the others still
spin for `spin.DRAIN_S` before the process shuts down.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable

from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from .spin import run_nodes

# node name -> (module in ssrl_ros.nodes, class)
NODES = {"target_publisher": ("target_publisher", "TargetPublisher"),
         "learner": ("learner", "Learner"), "reward": ("reward", "RewardNode"),
         "recorder": ("recorder", "Recorder")}
USAGE = f"usage: container NODE [NODE ...] [--ros-args ...]   (NODE: {', '.join(NODES)})"


def node_factory(name: str) -> Callable[[], Node]:
    module, cls = NODES[name]
    return getattr(importlib.import_module(f"{__package__}.{module}"), cls)


def node_factories(names: list[str]) -> list[Callable[[], Node]]:
    """One factory per name, in order."""
    return [node_factory(n) for n in names]


def node_names(argv: list[str]) -> list[str]:
    """The command line's words that are not ROS arguments (argv[0] is the program)."""
    return remove_ros_args(argv)[1:]


def parse_nodes(names: list[str]) -> list[str]:
    """The node names of the command line, checked (ValueError with the reason)."""
    if not names:
        raise ValueError("name at least one node")
    unknown = [n for n in names if n not in NODES]
    if unknown:
        raise ValueError(f"unknown node '{unknown[0]}' (valid: {', '.join(NODES)})")
    if len(set(names)) != len(names):
        raise ValueError("each node can run only once in a process")
    return names


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    names = node_names(argv)
    if any(n in ("-h", "--help") for n in names):
        print(USAGE)
        return 0
    try:
        parse_nodes(names)
    except ValueError as exc:
        print(f"container: error: {exc}\n{USAGE}", file=sys.stderr)
        return 2
    return run_nodes(node_factories(names), argv, drain="recorder" in names)


if __name__ == "__main__":
    raise SystemExit(main())
