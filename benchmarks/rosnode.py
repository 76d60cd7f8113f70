"""The start-up and shutdown the benchmark scripts share: one rclpy node on one executor."""

import contextlib

import rclpy
from rclpy.executors import ExternalShutdownException

from ssrl_ros.nodes.common import restore_signal_handlers, stop_signal_thread


@contextlib.contextmanager
def node_on(name: str, make_executor):
    """rclpy initialised, a node `name` on `make_executor()`; Ctrl-C and SIGTERM end the block
    quietly; everything is shut down on the way out."""
    rclpy.init()
    node = rclpy.create_node(name)
    ex = make_executor()
    ex.add_node(node)
    try:
        yield node, ex
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        handlers = stop_signal_thread()  # before anything is destroyed (see its docstring)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        restore_signal_handlers(handlers)
