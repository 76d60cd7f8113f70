"""run_nodes' shutdown after SIGINT or SIGTERM: rclpy's signal thread is joined before anything
of rclpy is destroyed (it used to trigger a freed guard condition: SIGSEGV in about 1 stop in
30), and a second signal during the shutdown does not cut it short."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from .conftest import REPO

NODE = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from rclpy.signals import get_current_signal_handlers_options
    from ssrl_ros.nodes.spin import run_node

    class SlowToClose(Node):
        def __init__(self):
            super().__init__("slow_to_close")
            self.create_timer(0.1, lambda: None)
            print("up", flush=True)

        def close(self):
            options = get_current_signal_handlers_options()
            print(f"closing; rclpy signal handlers {options.name}", flush=True)
            time.sleep(1.5)
            print("closed", flush=True)

    sys.exit(run_node(SlowToClose, drain=sys.argv[1] == "drain"))
""")


def _wait_for(proc: subprocess.Popen, lines: list[str], text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not any(line.startswith(text) for line in list(lines)):
        assert proc.poll() is None and time.monotonic() < deadline, "".join(lines)
        time.sleep(0.02)


@pytest.mark.parametrize("first, second, wait, drain", [
    (signal.SIGINT, signal.SIGTERM, True, False), (signal.SIGTERM, signal.SIGTERM, True, False),
    (signal.SIGINT, signal.SIGINT, False, False), (signal.SIGINT, signal.SIGTERM, True, True)],
    ids=["SIGINT", "SIGTERM", "SIGINT-twice", "SIGINT-recorders-process"])
def test_signal_thread_joined_first_and_a_second_signal_only_reported(first, second, wait,
                                                                     drain):
    """drain: as in a process with a recorder, where rclpy handles SIGTERM only."""
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-c", NODE, "drain" if drain else "-"], env=env,
                            stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")),
                              daemon=True)
    reader.start()
    try:
        _wait_for(proc, lines, "up\n", 60)
        time.sleep(0.3)
        proc.send_signal(first)
        if wait:
            _wait_for(proc, lines, "closing", 20)  # mid-shutdown
        else:
            time.sleep(0.02)  # as soon as Python has run the first one's handler
        proc.send_signal(second)
        proc.wait(20)
        reader.join(5)
        text = "".join(lines)
        assert proc.returncode == 0, text
        assert "closing; rclpy signal handlers NO" in text, text  # the thread is gone by then
        assert "closed" in text  # the second signal did not cut close() short
        assert f"{second.name} while shutting down" in text
        assert "Exception in" not in text  # a Ctrl-C is no callback's fatal error
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
