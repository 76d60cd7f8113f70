"""Real node processes over real DDS, confined to loopback in a DDS domain of their own."""

from __future__ import annotations

import gc
import os
import random
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(100, 199)))

import rclpy  # noqa: E402  (after the environment above)

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"


CRASH_SIGNALS = (signal.SIGSEGV, signal.SIGABRT, signal.SIGBUS, signal.SIGFPE, signal.SIGILL)


def _no_core_dump() -> None:  # runs in the child between fork and exec: no imports there
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


class NodeProcess:
    def __init__(self, node: str, log_dir: Path, kind: str = "6x6", remap=None, *,
                 crash_expected: bool = False, **params):
        self.name = node
        self.crash_expected = crash_expected  # a test that kills it with a crash signal
        self.log = log_dir / f"{node}-{time.monotonic_ns()}.log"
        cmd = [sys.executable, "-m", f"ssrl_ros.nodes.{node}", "--ros-args", "--params-file",
               str(CONFIG / "params.yaml"), "-p", f"kind:={kind}"]
        for k, v in params.items():
            cmd += ["-p", f"{k}:={v}"]
        for k, v in (remap or {}).items():
            cmd += ["-r", f"{k}:={v}"]
        env = dict(os.environ, PYTHONUNBUFFERED="1",
                   PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
        with open(self.log, "wb") as out:  # the child keeps its own descriptor of it
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env,
                                         preexec_fn=_no_core_dump if crash_expected else None)

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.name} did not finish in {timeout} s:\n"
                                 f"{self.text()}") from None

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def text(self) -> str:
        return self.log.read_text(errors="replace")


@pytest.fixture
def launch(tmp_path):
    procs: list[NodeProcess] = []

    def start(node: str, kind: str = "6x6", remap=None, *, crash_expected: bool = False,
              **params) -> NodeProcess:
        p = NodeProcess(node, tmp_path, kind, remap, crash_expected=crash_expected, **params)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.stop()
    # a node that died of a crash signal fails the test, whatever the test checked
    crashed = [p for p in procs if not p.crash_expected and p.proc.returncode is not None
               and -p.proc.returncode in CRASH_SIGNALS]
    if crashed:
        pytest.fail("\n".join(f"{p.name} died of {signal.Signals(-p.proc.returncode).name}:\n"
                               f"{p.text()[-3000:]}" for p in crashed))


@pytest.fixture(scope="session")
def ros():
    """rclpy in the test process (for probes: publishing, parameters, diagnostics)."""
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


@pytest.fixture
def ctx():
    """A context of the test's own, without rclpy's signal handlers (in-process executor
    tests)."""
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield context
    rclpy.try_shutdown(context=context)
    gc.collect()  # what the test left (executors and contexts refer to each other) goes now


class Probe:
    """A test-side node: collects /diagnostics statuses and messages on chosen topics."""

    def __init__(self, ros, name: str):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        self.ros = ros
        self.node = ros.create_node(name)
        # an executor of its own: rclpy's global one keeps a half-consumed wait-set generator
        # across calls, i.e. across tests and destroyed probes
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.status: dict[str, dict[str, str]] = {}
        self._kept = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            self.status[st.name] = {kv.key: kv.value for kv in st.values}

    def get(self, who: str, key: str, default=None):
        return self.status.get(f"ssrl_ros/{who}", {}).get(key, default)

    def spin_until(self, predicate, timeout: float, what: str = "") -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            if predicate():
                return
        raise AssertionError(f"timed out after {timeout} s waiting for {what}; "
                             f"diagnostics: {self.status}")

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def continue_learner(self, key: int, timeout: float = 30.0) -> None:
        """Answer a learner's start as the trial clock does: it goes on at the trial of stamp
        `key` (learner/continue_at)."""
        from sensor_msgs.msg import TimeReference

        from ssrl_ros.nodes.messages import key_to_stamp
        from ssrl_ros.nodes.topics import READY_QOS, TOPIC_CONTINUE_AT, TOPIC_LEARNER_RESUMED

        starts = []
        sub = self.node.create_subscription(TimeReference, TOPIC_LEARNER_RESUMED, starts.append,
                                            READY_QOS)
        self.spin_until(lambda: starts, timeout, "the learner's start")
        self.node.destroy_subscription(sub)
        pub = self.node.create_publisher(TimeReference, TOPIC_CONTINUE_AT, READY_QOS)
        pub.publish(TimeReference(header=starts[-1].header, time_ref=key_to_stamp(key)))
        self._kept.append(pub)  # latched: it must outlive this call

    def set_parameters(self, node: str, **values):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f"/{node}/set_parameters")
        assert client.wait_for_service(timeout_sec=20), f"/{node}/set_parameters not up"
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                for k, v in values.items()])
        fut = client.call_async(req)
        self.executor.spin_until_future_complete(fut, timeout_sec=20)
        self.node.destroy_client(client)
        return fut.result().results

    def get_parameters(self, node: str, *names):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        client = self.node.create_client(GetParameters, f"/{node}/get_parameters")
        assert client.wait_for_service(timeout_sec=20)
        fut = client.call_async(GetParameters.Request(names=list(names)))
        self.executor.spin_until_future_complete(fut, timeout_sec=20)
        self.node.destroy_client(client)
        return [parameter_value_to_python(v) for v in fut.result().values]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def probe(ros, request):
    p = Probe(ros, "probe_" + request.node.name.replace("[", "_").replace("]", "").replace(
        "-", "_")[:40])
    yield p
    p.close()
