"""The nodes' status on /diagnostics (docs/spec.md §4): one DiagnosticStatus per node, named
`ssrl_ros/<node>`, its values as strings. bringup's progress bar follows the target
publisher's; the learner and the reward node report their state and drops the same way."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node


def status_array(node: Node, name: str, message: str, values: dict,
                 level: bytes = DiagnosticStatus.OK) -> DiagnosticArray:
    """A /diagnostics message with one status `ssrl_ros/<name>` holding `values`."""
    st = DiagnosticStatus(level=level, name=f"ssrl_ros/{name}",
                          hardware_id="ssrl_ros", message=message,
                          values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    arr = DiagnosticArray(status=[st])
    arr.header.stamp = node.get_clock().now().to_msg()
    return arr
