"""bringup: start target_publisher, learner and reward as separate processes, show progress,
summarise the run, and stop everything cleanly.

    bringup --kind 6x6 --rule SSin --trials 20000 [--seed 0] [--params-file FILE]
            [--set learner.c_sigma=0.5 ...] [--record [FILE] [--recorder-in NODE|own]]
            [--foxglove [--foxglove-port PORT]]

With --record the recorder runs in the reward node's process by default (nodes/container.py),
where it costs the graph much less than in a process of its own. --compose runs every node in
one process. --foxglove serves a live view of the run on 127.0.0.1 (ssrl_ros/live.py).

Stops all nodes on Ctrl-C or SIGINT (exit 130), on SIGTERM (exit 143) and when one of them dies
(its exit code is reported, exit 1). DDS discovery is confined to this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless the caller set it.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core import DEFAULT_KIND
from ..errors import SsrlError
from ..signals import StopSignalHandler
from . import OneLineParser
from .progress import progress_bar

NODES = ("target_publisher", "learner", "reward")
FOXGLOVE_PORT = 8765  # Foxglove's usual WebSocket port


class StopSignals(StopSignalHandler):
    """SIGINT and SIGTERM both stop the graph. The handler only records the first signal (the
    main loop looks every 0.1 s), so no exception lands half-way through starting or stopping a
    node process; later signals are reported. Set explicitly: a shell starts background jobs
    with SIGINT ignored, and without a handler SIGTERM would end bringup at once, leaving its
    nodes (in sessions of their own) running."""

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None
        self.stopping = False  # set once the nodes are being stopped, for whatever reason

    def handle(self, signum: int) -> None:
        if self.signum is None and not self.stopping:
            self.signum = signum
        else:
            self.report(f"\nbringup: {signal.Signals(signum).name}: already stopping the nodes "
                        "(each gets a few seconds, then SIGKILL)")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="bringup", description="Run the ssrl_ros graph: its three nodes, "
                      "each in a process of its own, and with --record a recorder.")
    p.add_argument("--kind", default=DEFAULT_KIND, help=f"data-set kind (default {DEFAULT_KIND})")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the arm: a name of config/robots.yaml, a DH table FILE.yaml or "
                   "FILE.urdf[:BASE:TIP] (default: the params file's, puma560)")
    p.add_argument("--rule", default=None, help="learner rule (default: the params file's)")
    p.add_argument("--trials", type=int, default=None, help="trials (default: params file)")
    p.add_argument("--seed", type=int, default=None, help="seed of data, init and noise")
    p.add_argument("--params-file", default=None, help="ROS params file (default "
                   "config/params.yaml of the installed package)")
    p.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="extra parameter override for one node, e.g. learner.c_sigma=0.5")
    p.add_argument("--record", nargs="?", const="", default=None, metavar="FILE",
                   help="record the run to MCAP (default runs/<kind>_<rule>_<time>.mcap)")
    p.add_argument("--recorder-in", default=None, choices=(*NODES, "own"),
                   help="with --record: the process the recorder runs in, a node's (default "
                   "reward: the recorder then costs the graph little) or its own")
    p.add_argument("--compose", action="store_true",
                   help="run all nodes in one process (nodes/container.py): the same nodes and "
                   "results, messages delivered in-process by DDS, several times faster")
    p.add_argument("--foxglove", action="store_true",
                   help="serve a live view (Foxglove WebSocket, 127.0.0.1 only): both arms, the "
                   "target, reward and position error, at most 30 times a second")
    p.add_argument("--foxglove-port", type=int, default=None, metavar="PORT",
                   help=f"with --foxglove: its port (default {FOXGLOVE_PORT}; 0: any free port)")
    p.add_argument("--rewards-out", default=None, help="also keep the per-trial rewards (.npz)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def node_command(node: str, params_file: str, overrides: dict[str, str]) -> list[str]:
    cmd = [sys.executable, "-m", f"ssrl_ros.nodes.{node}", "--ros-args", "--params-file",
           params_file]
    for k, v in overrides.items():
        cmd += ["-p", f"{k}:={v}"]
    return cmd


def container_command(nodes: Sequence[str], params_file: str,
                      overrides: dict[str, dict[str, str]]) -> list[str]:
    """Several nodes in one process (nodes/container.py); each override set for its node."""
    cmd = [sys.executable, "-m", "ssrl_ros.nodes.container", *nodes, "--ros-args",
           "--params-file", params_file]
    for node in nodes:
        for k, v in overrides[node].items():
            cmd += ["-p", f"{node}:{k}:={v}"]
    return cmd


def process_commands(processes: dict[str, list[str]], params_file: str,
                     overrides: dict[str, dict[str, str]]) -> dict[str, list[str]]:
    """The command of each process (name -> its nodes): a node's own, or a container's."""
    return {name: node_command(nodes[0], params_file, overrides[nodes[0]]) if len(nodes) == 1
            else container_command(nodes, params_file, overrides)
            for name, nodes in processes.items()}


def node_environment() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    pkg_parent = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (pkg_parent, env.get("PYTHONPATH")) if p)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Graph:
    """The graph's node processes (three, or four with a recorder of its own)."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}

    def start(self, commands: dict[str, list[str]]) -> None:
        """Start the processes (stop() stops those started, should this be interrupted)."""
        env = node_environment()
        for name, cmd in commands.items():
            log = self.log_dir / f"{name}.log"
            self.logs[name] = log
            with open(log, "wb") as out:  # the child keeps its own descriptor of it
                self.procs[name] = subprocess.Popen(cmd, env=env, stdout=out,
                                                    stderr=subprocess.STDOUT,
                                                    start_new_session=True)

    def poll(self) -> dict[str, int | None]:
        return {n: p.poll() for n, p in self.procs.items()}

    def stop(self, timeout: float = 5.0, last: Sequence[str] = (), grace: float = 0.5) -> None:
        """SIGINT every process; the `last` ones (a recorder's) `grace` seconds after the
        others have exited, so that they still take what was in flight."""
        self._interrupt([p for n, p in self.procs.items() if n not in last], timeout)
        rest = [p for n, p in self.procs.items() if n in last]
        if rest:
            time.sleep(grace)
            self._interrupt(rest, timeout)

    def crashed(self) -> dict[str, str]:
        """The processes that died of a signal other than the two stop() sends: SIGKILL, and
        SIGINT (a node interrupted while still starting up, before its handler is installed,
        dies of it by Python's default): name -> the signal's name."""
        out = {}
        for name, p in self.procs.items():
            code = p.returncode
            if code is not None and code < 0 and -code not in (signal.SIGKILL, signal.SIGINT):
                out[name] = signal.Signals(-code).name
        return out

    @staticmethod
    def _interrupt(procs: list[subprocess.Popen], timeout: float) -> None:
        """SIGINT, wait, and kill what outlives `timeout`."""
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for p in procs:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def tail(self, name: str, lines: int = 8) -> str:
        try:
            return "\n".join(self.logs[name].read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


def _listener(bar, live=None):
    """A tiny rclpy node in this process that follows the target publisher's progress (its
    /diagnostics status) on `bar` (None: no progress), and feeds the live view `live` the
    protocol topics, serialized, with a timer at its rate."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    # bringup handles SIGINT and SIGTERM itself: rclpy's signal thread would shut the context
    # down concurrently with the listener's destruction below
    rclpy.init(args=["--ros-args", "--disable-rosout-logs"],
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("bringup_progress")

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "ssrl_ros/target_publisher":
                v = {kv.key: kv.value for kv in st.values}
                if "trials" in v:
                    bar.total = int(v["trials"])
                bar.update(int(v.get("trial", 0)) - bar.n)
                bar.set_postfix_str(f"phase {v.get('phase', '?')}, mean reward "
                                    f"{float(v.get('mean_reward', 'nan')):.3f}", refresh=False)

    if bar is not None:
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    if live is not None:
        # best effort: the view never holds back a reliable publisher of the graph
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic in live.topics:
            node.create_subscription(PoseStamped if topic == "target" else JointState, topic,
                                     lambda data, t=topic: live.add(t, data), qos, raw=True)
        node.create_timer(1.0 / live.rate, lambda: live.tick(time.monotonic()))
    return rclpy, node


def _live_view(port: int, robot: str | None):
    """The live view's server, its address on stderr; None (and why, on stderr) if it cannot
    start, e.g. on a port in use."""
    from ..core.robot import get_robot
    from ..live import LiveView

    try:
        live = LiveView(get_robot(robot), port=port)
    except Exception as exc:  # noqa: BLE001 - the SDK's errors have no common class
        print(f"bringup: error: cannot start the live view on 127.0.0.1:{port}: {exc}",
              file=sys.stderr)
        return None
    print(f"bringup: live view at {live.url} (Foxglove: open a connection to it; layout "
          "config/foxglove_layout.json), at most 30 trials/s", file=sys.stderr, flush=True)
    return live


def summarise(rewards_file: Path, wall: float) -> str:
    from ..report.results import segment_slices

    d = np.load(rewards_file)
    r = d["rewards"]
    lines = [f"run complete: {r.size} trials ({d['kind']}, seed {int(d['seed'])})"]
    for name, sl in segment_slices(r.size).items():
        lines.append(f"  mean reward {name:20s} {100 * np.nanmean(r[sl]):6.2f} %")
    tw = float(d["wall_time_s"])
    lines.append(f"  trial loop {tw:.2f} s = {r.size / tw:.0f} trials/s (bringup wall time "
                 f"{wall:.1f} s), {int(d['resends'])} re-sends")
    return "\n".join(lines)


def check_arguments(args: argparse.Namespace) -> str:
    """The kind, rule, trials and params file, before anything starts; returns the params
    file."""
    from ..config import config_dir
    from ..core.datasets import get_kind
    from ..core.robot import get_robot
    from ..core.rules import get_rule

    kind = get_kind(args.kind)
    if args.robot is not None:
        file, sep, links = args.robot.partition(":")
        if os.path.isfile(file):  # the nodes' working folder is another
            args.robot = str(Path(file).resolve()) + sep + links
        get_robot(args.robot).arm(kind.n_joints)
    if args.rule is not None:
        get_rule(args.rule)
    if args.trials is not None and args.trials < 2:
        raise SsrlError(f"--trials must be >= 2, got {args.trials}")
    params_file = args.params_file or str(config_dir() / "params.yaml")
    if not os.path.isfile(params_file):
        raise SsrlError(f"params file {params_file} does not exist")
    return params_file


def node_overrides(args: argparse.Namespace) -> dict[str, dict[str, str]]:
    """Each node's parameter overrides (node -> name -> value): --kind, --seed, --rule, --trials,
    then --set."""
    overrides: dict[str, dict[str, str]] = {n: {"kind": args.kind} for n in NODES}
    overrides["recorder"] = {}
    if args.robot is not None:
        for params in overrides.values():
            params["robot"] = args.robot
    if args.seed is not None:
        overrides["target_publisher"]["seed"] = overrides["learner"]["seed"] = str(args.seed)
    if args.rule is not None:
        overrides["learner"]["rule"] = args.rule
    if args.trials is not None:
        overrides["target_publisher"]["trials"] = str(args.trials)
    for item in args.set:
        node, param, value = _parse_set(item, list(overrides), recording=args.record is not None)
        overrides[node][param] = value
    return overrides


def _parse_set(item: str, nodes: list[str], recording: bool) -> tuple[str, str, str]:
    """--set NODE.PARAM=VALUE -> (node, param, value)."""
    try:
        target, value = item.split("=", 1)
        node, param = target.split(".", 1)
    except ValueError:
        raise SsrlError(f"--set expects NODE.PARAM=VALUE, got '{item}'") from None
    if node not in nodes:
        raise SsrlError(f"unknown node '{node}' (valid: {', '.join(nodes)})")
    if node == "recorder" and (not recording or param == "output"):
        raise SsrlError("recorder settings need --record (and the file is --record FILE)")
    return node, param, value


def check_options(args: argparse.Namespace) -> int:
    """The options that need another one; returns the live view's port."""
    if args.recorder_in is not None and args.record is None:
        raise SsrlError("--recorder-in needs --record")
    if args.foxglove_port is not None and not args.foxglove:
        raise SsrlError("--foxglove-port needs --foxglove")
    port = FOXGLOVE_PORT if args.foxglove_port is None else args.foxglove_port
    if not 0 <= port <= 65535:
        raise SsrlError(f"--foxglove-port must be in 0..65535, got {port}")
    return port


def recording_path(args: argparse.Namespace) -> str | None:
    """With --record, the recording's file, which must not exist yet."""
    if args.record is None:
        return None
    path = args.record or time.strftime(
        f"runs/{args.kind}_{args.rule or 'rule'}_%Y%m%d_%H%M%S.mcap")
    if os.path.exists(path):
        raise SsrlError(f"{path} exists; recordings are never overwritten")
    return path


def add_run_overrides(overrides: dict[str, dict[str, str]], rewards_file: Path,
                      record_path: str | None) -> None:
    """Where the target publisher writes the rewards and the recorder the recording."""
    overrides["target_publisher"]["rewards_out"] = str(rewards_file)
    if record_path is not None:
        overrides["recorder"]["output"] = os.path.abspath(record_path)
        # trial 0 waits until the recorder has matched every protocol topic
        overrides["target_publisher"].setdefault("wait_for_recorder", "true")


def process_layout(compose: bool, recorder_in: str | None,
                   record: bool) -> dict[str, list[str]]:
    """Process name -> the nodes it runs: one process per node, or all in one (--compose);
    the recorder in a node's process (by default the reward node's) or in its own."""
    processes = {"+".join(NODES): list(NODES)} if compose else {n: [n] for n in NODES}
    if record:
        if recorder_in == "own":
            processes["recorder"] = ["recorder"]
        else:
            host = next(name for name, ns in processes.items()
                        if (recorder_in or "reward") in ns)
            processes[f"{host}+recorder"] = processes.pop(host) + ["recorder"]
    return processes


def run_graph(graph: Graph, commands: dict[str, list[str]], processes: dict[str, list[str]],
              bar, live, quiet: bool) -> int:
    """Start the node processes, follow the run, stop them all; returns the exit code."""
    clock = next(name for name, ns in processes.items() if "target_publisher" in ns)
    listener = None
    code = 0
    stop = StopSignals().install()
    try:
        graph.start(commands)
        if (live is not None or not quiet) and stop.signum is None:
            listener = _listener(None if quiet else bar, live)
        code = _follow(graph, clock, stop, listener)
    finally:
        stop.stopping = True
        if _stop_graph(graph, last=[n for n, ns in processes.items() if "recorder" in ns]):
            code = code or 1
        if listener is not None:
            rclpy_mod, node = listener
            node.destroy_node()
            rclpy_mod.try_shutdown()
        if live is not None:
            live.stop()
        stop.restore()
    return code


def _follow(graph: Graph, clock: str, stop: StopSignals, listener) -> int:
    """Spin the listener (or wait) until the run ends: the exit code."""
    code = 0
    while stop.signum is None:
        if listener is not None:
            rclpy_mod, node = listener
            rclpy_mod.spin_once(node, timeout_sec=0.1)
        else:
            time.sleep(0.1)
        exited = _exit_code(graph, clock)
        if exited is not None:
            code = exited
            break
    if stop.signum is not None:
        print(f"\nbringup: interrupted ({signal.Signals(stop.signum).name}), stopping the "
              "nodes", file=sys.stderr)
        code = 128 + stop.signum
    return code


def _exit_code(graph: Graph, clock: str) -> int | None:
    """None while the run goes on; 0 once the trial clock's process is done; 1 (with the log's
    tail) when it, or another process before it, exited with an error."""
    status = graph.poll()
    tp = status[clock]
    if tp is not None:
        if tp != 0:
            print(f"\nbringup: {clock} exited with code {tp}:\n"
                  f"{graph.tail(clock)}", file=sys.stderr)
            return 1
        return 0
    crashed = {n: c for n, c in status.items() if c is not None}
    if crashed:
        name, c = next(iter(crashed.items()))
        print(f"\nbringup: {name} exited with code {c} before the run completed:\n"
              f"{graph.tail(name)}", file=sys.stderr)
        return 1
    return None


def _stop_graph(graph: Graph, last: Sequence[str]) -> bool:
    """Stop every process (`last` after the others); True if one died of a signal."""
    graph.stop(last=last)
    crashed = graph.crashed()
    for name, sig in crashed.items():
        print(f"bringup: {name} died of {sig}; its log: {graph.logs[name]}", file=sys.stderr)
    return bool(crashed)


def report(code: int, rewards_file: Path, record_path: str | None, live, wall: float) -> int:
    """What the run did, on stdout (the live view's share on stderr); returns `code`."""
    if live is not None:
        print(f"bringup: the live view sent {live.sent} trials ({live.sent / wall:.1f} per "
              "second)", file=sys.stderr)
    if code == 0:
        print(summarise(rewards_file, wall))
        if record_path:
            print(f"  recording: {record_path}")
    return code


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        params_file = check_arguments(args)
        overrides = node_overrides(args)
        port = check_options(args)
        record_path = recording_path(args)
    except SsrlError as exc:
        print(f"bringup: error: {exc}", file=sys.stderr)
        return 2

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    work = Path(tempfile.mkdtemp(prefix="ssrl_bringup_"))
    rewards_file = Path(args.rewards_out) if args.rewards_out else work / "rewards.npz"
    add_run_overrides(overrides, rewards_file, record_path)
    processes = process_layout(args.compose, args.recorder_in, record_path is not None)
    commands = process_commands(processes, params_file, overrides)
    # before the bar starts: a bar already drawn would share its line
    print(f"bringup: {args.kind}, rule {args.rule or '(params file)'}, logs in {work}",
          file=sys.stderr)
    t0 = time.monotonic()
    live = _live_view(port, args.robot) if args.foxglove else None  # before the bar, too
    if args.foxglove and live is None:
        return 2
    bar = progress_bar(args.trials, unit="trials", quiet=args.quiet)  # total: from the run
    code = run_graph(Graph(work), commands, processes, bar, live, args.quiet)
    wall = time.monotonic() - t0
    bar.close()
    return report(code, rewards_file, record_path, live, wall)


if __name__ == "__main__":
    raise SystemExit(main())
