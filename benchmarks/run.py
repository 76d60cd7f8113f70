"""`make bench`: the performance measurements of docs/benchmarks.md, in one run, as one table.

Every ratio compares two numbers measured here, now, on this machine.
    python benchmarks/run.py [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
ENV = dict(os.environ, PYTHONPATH=str(ROOT))

from ssrl_ros.core.engine import ExperimentConfig, prepare_run, run_experiment, simulate_many  # noqa: E402, I001
from ssrl_ros.core.network import Network, layer_sizes  # noqa: E402
from ssrl_ros.core.datasets import get_kind  # noqa: E402
from ssrl_ros.core.robot import puma560  # noqa: E402
from ssrl_ros.core.hyper import HyperParameters  # noqa: E402
from ssrl_ros.core.rules import PAPER_RULES as RULE_NAMES  # noqa: E402
from tests.core.numpy_reference import run_reference  # noqa: E402
from benchmarks.stats import median_ci  # noqa: E402

ROWS: list[tuple[str, str, str]] = []
RAW: dict[str, object] = {}  # the single measurements behind some rows, saved with them


def row(name: str, value: str, target: str = "") -> None:
    ROWS.append((name, value, target))
    print(f"  {name:58s} {value:>22s}  {target}", flush=True)


def machine() -> str:
    cpu = "?"
    with contextlib.suppress(OSError, StopIteration), open("/proc/cpuinfo") as f:
        cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    import numba

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy "
            f"{np.__version__}, numba {numba.__version__}")


def peak_flops() -> float:
    n = 2000
    a = np.random.default_rng(0).standard_normal((n, n))
    a @ a
    best = min(_time(lambda: a @ a) for _ in range(3))
    return 2 * n**3 / best


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def useful_flops_per_trial(kind: str) -> int:
    """Multiply-adds counted as 2: forward (hidden 2IH, output 3KJ), hidden error (2KJ + 2HJ),
    hidden update (2IH), output updates (~10KJ)."""
    k = get_kind(kind)
    n_in, n_h, n_k, n_out = layer_sizes(k.n_inputs, k.n_joints)
    return 4 * n_in * n_h + 15 * n_k * n_out + 2 * n_h * n_out


# The engine before the position errors were measured: the speed the engine keeps with them
REFERENCE_COMMIT = "f88c8e6"


def engine_full(runs: int, trials: int, root: Path = ROOT) -> tuple[float, float]:
    """(wall s, peak RSS MB) of the full protocol in a fresh process, end to end, the position
    errors included where the engine at `root` measures them (as `ssrl experiment` does): the
    import and the compiled kernels' load from numba's disk cache included (a process before
    it fills that cache, as any earlier run does), the report excluded."""
    head = ("import inspect, resource, sys, time; t = time.perf_counter()\n"
            f"sys.path.insert(0, {str(root)!r})\n"
            "from ssrl_ros.core.engine import ExperimentConfig, run_experiment\n"
            "kw = {'errors': {}} if 'errors' in inspect.signature(run_experiment).parameters "
            "else {}\n")
    env = dict(ENV, PYTHONPATH=str(root))
    subprocess.run([sys.executable, "-c", head + "run_experiment(ExperimentConfig("
                    "kinds=['3x3'], runs=1, trials=200), **kw)"], check=True, env=env)
    code = head + (f"run_experiment(ExperimentConfig(runs={runs:d}, trials={trials:d}), **kw)\n"
                   "print(time.perf_counter() - t, "
                   "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env).stdout.split()
    return float(out[0]), float(out[1]) / 1024


@contextlib.contextmanager
def worktree(commit: str):
    """A checkout of `commit` (a git worktree in a temporary folder), or None where this is no
    git clone with that commit; removed afterwards."""
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="ssrl_reference_")) / "tree"
    done = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(folder),
                           commit], capture_output=True, text=True)
    try:
        yield folder if done.returncode == 0 else None
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder)],
                       capture_output=True)


def side_by_side(measure, pairs: int, folder: Path) -> tuple[list[float], list[float]]:
    """`measure(root)` here and at `folder`, `pairs` times in alternating order: this machine's
    speed changes within minutes, so only a ratio of runs side by side says whether a change
    kept the speed."""
    ours, theirs = [], []
    for i in range(pairs):
        for mine in ((True, False) if i % 2 == 0 else (False, True)):
            (ours if mine else theirs).append(measure(ROOT if mine else folder))
    return ours, theirs


def ratio_rows(label: str, ours: list[float], theirs: list[float], target: str,
               unit: str) -> None:
    ratio = statistics.median(o / t for o, t in zip(ours, theirs, strict=True))
    row(f"{label}, {len(ours)} pairs", f"{ratio:.3f}x", target)
    row(f"  this / that ({unit})", " ".join(f"{o:.0f}/{t:.0f}" if o > 100 else f"{o:.1f}/{t:.1f}"
                                           for o, t in zip(ours, theirs, strict=True)))


def engine_vs_commit(runs: int, trials: int, pairs: int, commit: str = REFERENCE_COMMIT,
                     label: str = "") -> None:
    """The full protocol here and at `commit`, in fresh processes, side by side."""
    with worktree(commit) as folder:
        if folder is None:
            row(f"engine vs {commit}", "no such commit here (a shallow clone?)")
            return
        ours, theirs = side_by_side(lambda root: engine_full(runs, trials, root)[0], pairs,
                                    folder)
        RAW[f"engine_vs_{commit}"] = {"ours": ours, "theirs": theirs}
        ratio_rows(label or f"engine (with position errors) / engine of {commit} (none)",
                   ours, theirs, "<= 1.0x", "s")


def graph_vs_commit(trials: int, pairs: int, commit: str) -> None:
    """Plain and recorded 6x6 bringups here and at `commit`, side by side (throughput)."""
    rec_path = Path(f"/tmp/ssrl_bench_vs_{os.getpid()}.mcap")
    with worktree(commit) as folder:
        if folder is None:
            row(f"graph vs {commit}", "no such commit here (a shallow clone?)")
            return
        for root in (ROOT, folder):  # numba's disk cache of each tree filled
            bringup("6x6", 200, root=root)
        for label, record in (("plain", None), ("recorded", rec_path)):
            ours, theirs = side_by_side(
                lambda root, record=record: _fresh_bringup(trials, record, root), pairs, folder)
            RAW[f"graph_{label}_vs_{commit}"] = {"ours": ours, "theirs": theirs}
            ratio_rows(f"bringup 6x6 {label}, {trials} trials: this / {commit}", ours, theirs,
                       ">= 0.95x", "trials/s")


def _fresh_bringup(trials: int, record: Path | None, root: Path) -> float:
    """Trials/s of one 6x6 bringup; a recording is never overwritten, so each takes a new file."""
    if record is not None:
        record.unlink(missing_ok=True)
    try:
        return bringup("6x6", trials, record, root=root).trials_per_s
    finally:
        if record is not None:
            record.unlink(missing_ok=True)


def versus_rows(q: bool, commit: str) -> None:
    """This tree against `commit`, side by side: the engine's full protocol and the graph."""
    engine_vs_commit(5 if q else 50, 20000, 2 if q else 4, commit,
                     f"engine, full protocol: this / {commit}")
    graph_vs_commit(3000 if q else 10000, 2 if q else 8, commit)


def _repeated(a: np.ndarray, n: int) -> np.ndarray:
    """`a` n times along a new first axis (the reference's lanes), as a copy."""
    return np.broadcast_to(a, (n, *a.shape)).copy()


def engine_vs_reference(trials: int = 1000) -> tuple[float, float, float]:
    """(engine s, reference s, useful flops) on the same slice: 6x6 and 30x3, 8 rules, 2 runs,
    data prepared beforehand (the engine runs the 8 rules as lanes, as `ssrl experiment` does)."""
    t_engine = t_ref = flops = 0.0
    robot = puma560()
    for kind in ("6x6", "30x3"):
        for run in range(2):
            inputs = prepare_run(kind, trials, 0, run)
            simulate_many(inputs, RULE_NAMES)
            t_engine += _time(functools.partial(simulate_many, inputs, RULE_NAMES))
            d, p, B = inputs.dataset, inputs.params, len(RULE_NAMES)
            J = d.kind.n_joints
            rep = functools.partial(_repeated, n=B)
            args = (rep(d.inputs), rep(d.targets), rep(inputs.noise), rep(p.V), rep(p.W),
                    rep(p.S), list(RULE_NAMES), HyperParameters(), robot.lower[:J],
                    robot.upper[:J])
            t_ref += _time(functools.partial(run_reference, *args))
            flops += useful_flops_per_trial(kind) * trials * B
    return t_engine, t_ref, flops


def single_step() -> float:
    net = Network(6, 6, rule="SSin", seed=0)
    xs = np.random.default_rng(0).uniform(size=(20000, 6))
    for x in xs[:200]:
        net.act(x)
        net.learn(0.9)
    samples = []
    for i in range(0, 20000, 100):
        t = time.perf_counter()
        for x in xs[i:i + 100]:
            net.act(x)
            net.learn(0.9)
        samples.append((time.perf_counter() - t) / 100)
    return statistics.median(samples)


@dataclass
class Bringup:
    trials_per_s: float  # over the trial loop, as bringup reports it
    cpu_s: float  # user + system CPU of bringup and every process it started, start-up included


def bringup(kind: str, trials: int, record: Path | None = None,
            recorder_in: str = "reward", compose: bool = False,
            extra: tuple[str, ...] = (), root: Path = ROOT) -> Bringup:
    cmd = [sys.executable, "-m", "ssrl_ros.cli.bringup", "--kind", kind, "--trials",
           str(trials), "--quiet"] + (["--compose"] if compose else []) + list(extra)
    if record is not None:
        cmd += ["--record", str(record), "--recorder-in", recorder_in]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(cmd, capture_output=True, text=True, env=dict(ENV, PYTHONPATH=str(root)),
                         timeout=1800)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # bringup has reaped its nodes
    m = re.search(r"= (\d+) trials/s", out.stdout)
    if out.returncode != 0 or not m:
        raise RuntimeError(f"bringup failed:\n{out.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return Bringup(float(m.group(1)), cpu)


def pingpong(seconds: float = 5.0, executor: str = "") -> float:
    """Round trips/s of two rclpy processes echoing a JointState; executor "events" spins the
    nodes' executor instead of rclpy's SingleThreadedExecutor."""
    script = str(ROOT / "benchmarks" / "pingpong.py")
    extra = [executor] if executor else []
    pong = subprocess.Popen([sys.executable, script, "pong", *extra], env=ENV)
    try:
        out = subprocess.run([sys.executable, script, "ping", str(seconds), *extra], env=ENV,
                             capture_output=True, text=True, timeout=120, check=True)
        return float(out.stdout.split()[-1])
    finally:
        pong.send_signal(2)
        try:
            pong.wait(10)
        except subprocess.TimeoutExpired:  # seen once: stuck at exit; it has done its part
            pong.kill()
            pong.wait()


def skeleton(seconds: float, mode: str) -> float:
    """Trials/s of the protocol alone (benchmarks/skeleton.py), `typed` or `raw` messages."""
    script = str(ROOT / "benchmarks" / "skeleton.py")
    peers = [subprocess.Popen([sys.executable, script, role, mode], env=ENV)
             for role in ("learner", "reward")]
    try:
        out = subprocess.run([sys.executable, script, "clock", mode, str(seconds)], env=ENV,
                             capture_output=True, text=True, timeout=120, check=True)
        return float(out.stdout.split()[-1])
    finally:
        for p in peers:
            p.terminate()  # SIGTERM: rclpy shuts the context down, the spin ends
        for p in peers:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def node_callbacks(trials: int) -> list[float]:
    """µs per trial in the target publisher's, learner's and reward node's callbacks, called
    directly in one process without DDS (benchmarks/callbacks.py)."""
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "callbacks.py"),
                          str(trials)], env=ENV, capture_output=True, text=True, timeout=600,
                         check=True)
    return [float(v) for v in out.stdout.split()[-3:]]


def scaling(trials_list, runs_list) -> list[tuple[int, int, float]]:
    out = []
    for runs, trials in [(r, 2000) for r in runs_list] + [(10, t) for t in trials_list]:
        cfg = ExperimentConfig(kinds=["6x6"], runs=runs, trials=trials)
        out.append((runs, trials, _time(functools.partial(run_experiment, cfg))))
    return out


def engine_rows(q: bool, peak: float) -> None:
    """Targets 1 and 4: the batch engine's full protocol, its numpy reference, its scaling."""
    runs, trials = (5, 20000) if q else (50, 20000)
    walls, rss = zip(*(engine_full(runs, trials) for _ in range(1 if q else 2)), strict=True)
    wall, rss = min(walls), max(rss)
    work = 6 * 8 * runs * trials
    other = f" (runs: {', '.join(f'{w:.1f}' for w in walls)})" if len(walls) > 1 else ""
    row(f"batch engine, full protocol ({work / 1e6:.0f} M network-trials), fresh process, best",
        f"{wall:.1f} s" + other, "<= 12 s (50 runs)")
    row("batch engine peak RSS", f"{rss:.0f} MB", "<= 2048 MB")
    engine_vs_commit(5 if q else 50, trials, 2 if q else 4)

    t_eng, t_ref, flops = engine_vs_reference(500 if q else 1000)
    row("engine vs plain vectorised numpy (same slice)", f"{t_ref / t_eng:.1f}x faster", ">= 5x")
    per_trial = sum(useful_flops_per_trial(k) for k in ("3x3", "6x3", "6x6", "21x3", "30x3",
                                                         "24x6")) / 6
    achieved = work * per_trial / wall
    row("engine useful FLOP/s / peak matmul FLOP/s", f"{100 * achieved / peak:.1f} %")
    row("  (slice: engine useful GFLOP/s, single thread)", f"{flops / t_eng / 1e9:.2f}")

    print("scaling (6x6, 8 rules):")
    for runs_, trials_, t in scaling([2000, 5000, 20000] if not q else [2000, 5000],
                                     [1, 10, 50, 200] if not q else [1, 10, 50]):
        per = t / (8 * runs_ * trials_) * 1e9
        row(f"  runs {runs_:4d} x trials {trials_:6d}", f"{t:.2f} s = {per:.0f} ns/trial")


def graph_rows(q: bool) -> None:
    """Targets 2 and 3: the learner step, the nodes' callbacks, the graph over DDS."""
    step = single_step()
    row("single learner step (act + learn, 6x6), median", f"{step * 1e6:.1f} us", "<= 30 us")

    tp_us, learner_us, reward_us = node_callbacks(5000 if q else 20000)
    row("the nodes' callbacks per trial, one process, no DDS (tp / learner / reward)",
        f"{tp_us:.1f} / {learner_us:.1f} / {reward_us:.1f} us")

    # One pair of a plain and a recorded bringup spreads by +-10 points (the machine's spells,
    # and where the scheduler puts three processes on two cores), so the recording cost is the
    # median over many rounds of short bringups, with a confidence interval of that median.
    g_trials, rounds = (3000, 2) if q else (10000, 16)
    rtt_events = pingpong(3 if q else 5, "events")
    row("DDS ping-pong, two rclpy processes (the nodes' EventsExecutor)",
        f"{rtt_events:.0f} round trips/s")
    skel_typed = skeleton(3 if q else 5, "typed")
    skel_raw = skeleton(3 if q else 5, "raw")
    row("protocol skeleton, 3 processes, rclpy message objects", f"{skel_typed:.0f} trials/s")
    row("protocol skeleton, 3 processes, serialized (as the nodes)", f"{skel_raw:.0f} trials/s")
    by_round: list[dict[str, Bringup]] = []  # each round's bringups, by variant
    rtts, sizes = [], []
    rec_path = Path(f"/tmp/ssrl_bench_{os.getpid()}.mcap")
    variants = {
        "plain": lambda: bringup("6x6", g_trials),
        "rec": lambda: bringup("6x6", g_trials, rec_path),
        # the same recording without the arms' /tf and /robot_description
        "rec_noarms": lambda: bringup("6x6", g_trials, rec_path,
                                      extra=("--set", "recorder.arms=false")),
        "own": lambda: bringup("6x6", g_trials, rec_path, recorder_in="own"),
        "compose": lambda: bringup("6x6", g_trials, compose=True),
        "compose_rec": lambda: bringup("6x6", g_trials, rec_path, compose=True),
    }
    print(f"  ({rounds} rounds of 6x6 bringups, {g_trials} trials each ...)", flush=True)
    try:
        for i in range(rounds):
            by_round.append({})
            # the ping-pong measures the middleware next to the plain bringup, since one
            # ping-pong alone varied by up to 1.5x between runs of the benchmark; every other
            # round runs in reverse, so what running first or second does to a run (or a
            # drift over a round) biases half of the rounds one way and half the other;
            # the other variants run in half of the rounds, as many forward as in reverse
            order = ["ping", "plain", "rec", "rec_noarms"]
            if (i // 2) % 2 == 0 or q:
                order += ["own", "compose", "compose_rec"]
            for name in order if i % 2 == 0 else order[::-1]:
                if name == "ping":
                    rtts.append(pingpong(3 if q else 4))
                    continue
                by_round[i][name] = variants[name]()
                if rec_path.exists():
                    if name in ("rec", "rec_noarms"):
                        sizes.append((name, rec_path.stat().st_size))
                    rec_path.unlink()
            print(f"  (round {i + 1} of {rounds} done)", flush=True)
    finally:
        rec_path.unlink(missing_ok=True)
    RAW["bringups_trials_per_s_and_cpu_s_by_round"] = [
        {k: [b.trials_per_s, b.cpu_s] for k, b in r.items()} for r in by_round]
    RAW["pingpong_round_trips_per_s"] = rtts
    runs_of = {k: [r[k] for r in by_round if k in r] for k in variants}
    rate = {k: [b.trials_per_s for b in v] for k, v in runs_of.items()}
    plain, rec = rate["plain"], rate["rec"]
    n = f"median of {rounds}"

    def spread(values: list[float], fmt: str = ".0f") -> str:
        return f" ({min(values):{fmt}}-{max(values):{fmt}})" if len(values) > 1 else ""

    p_med = statistics.median(plain)
    row(f"bringup 6x6, {g_trials} trials, {n}", f"{p_med:.0f} trials/s{spread(plain)}",
        ">= 1200")
    rtt = statistics.median(rtts)
    row(f"DDS ping-pong, two rclpy processes (rclpy executor), {n}",
        f"{rtt:.0f} round trips/s{spread(rtts)}")
    ratios = [p / r for p, r in zip(plain, rtts, strict=True)]
    row("  trials/s / round trips/s (rclpy executor; median of the rounds)",
        f"{statistics.median(ratios):.2f}{spread(ratios, '.2f')}", ">= 0.5")
    row("  trials/s / round trips/s (EventsExecutor)", f"{p_med / rtt_events:.2f}")
    row("  trials/s / serialized skeleton trials/s (the nodes' own cost)",
        f"{p_med / skel_raw:.2f}")
    row(f"bringup 6x6 recorded (recorder in the reward process), {n}",
        f"{statistics.median(rec):.0f} trials/s{spread(rec)}")

    def median_with_ci(values: list[float], sign: str = "") -> str:
        lo, hi, coverage = median_ci(values)
        return (f"{statistics.median(values):{sign}.1f} % ({100 * coverage:.0f} % CI "
                f"{lo:{sign}.1f} to {hi:{sign}.1f}")

    def cost(base: str, recorded: str) -> str:
        """Round by round, the share of throughput that recording cost, in %: the median,
        its confidence interval and the range."""
        costs = [100 * (1 - r[recorded].trials_per_s / r[base].trials_per_s)
                 for r in by_round if base in r and recorded in r]
        return (f"{median_with_ci(costs)}; {len(costs)} rounds, {min(costs):.0f} to "
                f"{max(costs):.0f})")

    def cpu_per_trial(name: str) -> float:
        return statistics.median(b.cpu_s for b in runs_of[name]) / g_trials * 1e6

    row("  recording cost (median of the rounds)", cost("plain", "rec"), "<= 15 %")
    row("  the arms' /tf and /robot_description: recorded with / without (median of the rounds)",
        cost("rec_noarms", "rec"), "<= 5 %")
    extra_cpu = [100 * (r["rec"].cpu_s / r["plain"].cpu_s - 1) for r in by_round]
    row("  CPU per trial, all processes with start-up, plain / recorded (medians)",
        f"{cpu_per_trial('plain'):.0f} / {cpu_per_trial('rec'):.0f} us")
    row("    recorded / plain CPU, median of the rounds", median_with_ci(extra_cpu, "+") + ")")
    row("  recording cost, recorder in a process of its own", cost("plain", "own"))
    for name, label in (("rec", ""), ("rec_noarms", ", without the arms")):
        of = [size for n, size in sizes if n == name]
        if of:
            row(f"  recording size per {g_trials} trials{label}",
                f"{statistics.median(of) / 1e6:.1f} MB")
    composed, composed_rec = rate["compose"], rate["compose_rec"]
    c_med = statistics.median(composed)
    row(f"bringup 6x6 --compose (all nodes in one process), median of {len(composed)}",
        f"{c_med:.0f} trials/s{spread(composed)}")
    row("  --compose / three processes", f"{c_med / p_med:.1f}x")
    row("  recording cost with --compose (median of the rounds)",
        f"{cost('compose', 'compose_rec')}, {statistics.median(composed_rec):.0f} trials/s")


def timed_cli(*args: str) -> tuple[float, float]:
    """(wall s, peak RSS MB) of one `ssrl` command in a fresh process: start-up included."""
    code = ("import resource, subprocess, sys, time; t = time.perf_counter()\n"
            "subprocess.run([sys.executable, '-m', 'ssrl_ros', *sys.argv[1:]], check=True)\n"
            "print(time.perf_counter() - t, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    env = {k: v for k, v in ENV.items() if k != "PYTHONDONTWRITEBYTECODE"}  # as installed:
    # with the modules' bytecode cached (compiling the sources again costs a second)
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         check=True, env=env).stdout.split()
    return float(out[-2]), float(out[-1]) / 1024


def cli_rows(q: bool) -> None:
    """What a user waits for: `ssrl experiment` (every file), `ssrl report`, `ssrl sweep`."""
    import tempfile

    runs = "5" if q else "50"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        timed_cli("experiment", "--runs", "1", "--trials", "200", "--out", str(tmp / "warm"),
                  "--quiet")  # numba's disk cache filled, as by any earlier run
        walls, rss = zip(*(timed_cli("experiment", "--runs", runs, "--out", str(tmp / f"e{i}"),
                                     "--quiet") for i in range(1 if q else 2)), strict=True)
        row(f"ssrl experiment, full protocol ({runs} runs), every file, best",
            f"{min(walls):.1f} s (runs: {', '.join(f'{w:.1f}' for w in walls)})", "<= 15 s")
        row("  its peak RSS", f"{max(rss):.0f} MB", "<= 1024 MB")
        reports = [timed_cli("report", str(tmp / "e0"), "--quiet")[0] for _ in range(3)]
        row("ssrl report DIR (tables, figures, statistics), best of 3",
            f"{min(reports):.1f} s", "<= 3 s")
        sweep, _ = timed_cli("sweep", "--grid", "c_sigma=0.5,1", "--runs", runs, "--workers",
                             "2", "--out", str(tmp / "sweep"), "--quiet")
        row(f"ssrl sweep, 2 points of {runs} runs, LocalCluster of 2 workers",
            f"{sweep:.1f} s = {sweep / 2:.1f} s a point")




def recorder_work_per_trial(arms: bool, blocks: int = 12, n: int = 700) -> float:
    """The recorder's own work per trial (s), in this process, no DDS: the four protocol
    messages of `n` trials written (one 0.5 s flush at 1 400 trials/s), then the flush, with
    the arms their take and /tf writes; the median over `blocks` flushes, the first two left
    out."""
    from ssrl_ros.io import cdr
    from ssrl_ros.io.mcap_recorder import McapRecorder
    from ssrl_ros.io.tf import TF_TYPE, ArmTrack

    robot = puma560()
    joints, reward = cdr.JointStateEncoder(robot.joint_names), cdr.JointStateEncoder(("reward",))
    rng = np.random.default_rng(0)
    base = 1_700_000_000_000_000_000
    path = Path(f"/tmp/ssrl_bench_work_{os.getpid()}.mcap")
    path.unlink(missing_ok=True)
    rec = McapRecorder(path).start()
    channels = [rec.add_channel(t, ty) for t, ty in (
        ("/target", "geometry_msgs/msg/PoseStamped"), ("/target_joints", JOINT_STATE),
        ("/action", JOINT_STATE), ("/reward", JOINT_STATE))]
    tf, track = (rec.add_channel("/tf", TF_TYPE), ArmTrack(robot)) if arms else (None, None)
    times = []
    try:
        for b in range(blocks):
            msgs = []
            for key in range(base + b * n, base + (b + 1) * n):
                msgs += [(0, cdr.encode_pose_stamped(key, "base_link", (0.1, 0.2, 0.3),
                                                     (0.0, 0.0, 0.0, 1.0))),
                         (1, joints.encode(key, tuple(rng.uniform(-1, 1, 6)))),
                         (2, joints.encode(key, tuple(rng.uniform(-1, 1, 6)))),
                         (3, reward.encode(key, (0.5,)))]
            t0 = time.perf_counter()
            for c, data in msgs:
                now = time.time_ns()
                rec.write(channels[c], data, now, now)
                if track is not None and c in (1, 2):
                    track.add(c - 1, data, now)
            if track is not None:
                for t, data in track.take():
                    rec.write(tf, data, t, t)
            rec.flush()
            times.append((time.perf_counter() - t0) / n)
        rec.finish()
    finally:
        path.unlink(missing_ok=True)
    return statistics.median(times[2:])


JOINT_STATE = "sensor_msgs/msg/JointState"


def arms_rows(q: bool) -> None:
    """The arms' /tf and /robot_description alone: recorded bringups with and without them, in
    pairs of alternating order, more pairs than the graph section's rounds (the cost is small
    against the spread of single bringups on a shared machine)."""
    without, with_arms = recorder_work_per_trial(False), recorder_work_per_trial(True)
    row("the recorder's own work per trial, one process, no DDS: without / with the arms",
        f"{without * 1e6:.1f} / {with_arms * 1e6:.1f} us")
    trials, pairs = (3000, 4) if q else (6000, 24)
    rec_path = Path(f"/tmp/ssrl_bench_arms_{os.getpid()}.mcap")
    runs: dict[str, list[Bringup]] = {"rec": [], "rec_noarms": []}
    sizes: dict[str, list[int]] = {"rec": [], "rec_noarms": []}
    print(f"  ({pairs} pairs of recorded 6x6 bringups, {trials} trials each ...)", flush=True)
    try:
        for i in range(pairs):
            for name in ("rec", "rec_noarms") if i % 2 == 0 else ("rec_noarms", "rec"):
                extra = ("--set", "recorder.arms=false") if name == "rec_noarms" else ()
                runs[name].append(bringup("6x6", trials, rec_path, extra=extra))
                sizes[name].append(rec_path.stat().st_size)
                rec_path.unlink()
    finally:
        rec_path.unlink(missing_ok=True)
    costs = [100 * (1 - a.trials_per_s / b.trials_per_s)
             for a, b in zip(runs["rec"], runs["rec_noarms"], strict=True)]
    cpu = [100 * (a.cpu_s / b.cpu_s - 1)
           for a, b in zip(runs["rec"], runs["rec_noarms"], strict=True)]
    RAW["arms_pairs_trials_per_s_and_cpu_s"] = {k: [[b.trials_per_s, b.cpu_s] for b in v]
                                               for k, v in runs.items()}
    for label, values, target in (("throughput", costs, "<= 5 %"), ("CPU, all processes", cpu, "")):
        lo, hi, coverage = median_ci(values)
        row(f"the arms' cost in {label}, median of {pairs} pairs",
            f"{statistics.median(values):+.1f} % ({100 * coverage:.0f} % CI {lo:+.1f} to "
            f"{hi:+.1f})", target)
    for name, label in (("rec", "with"), ("rec_noarms", "without")):
        per = statistics.median(sizes[name]) / trials * 10000 / 1e6
        row(f"  recording size per 10000 trials, {label} the arms", f"{per:.1f} MB")


def robots_rows(q: bool) -> None:
    """Other arms' data sets for the full protocol, as the engine makes them (each run's poses
    once per joint count, then every kind's encoding), in a fresh process each: the chain's
    forward kinematics and the arm's feature bounds included, the kernels' load not."""
    from ssrl_ros.core.robot import robot_names

    code = ("import sys, time\n"
            f"sys.path.insert(0, {str(ROOT)!r})\n"
            "from ssrl_ros.core.datasets import dataset_from_poses, get_kind, get_layout\n"
            "from ssrl_ros.core.engine import run_poses\n"
            "from ssrl_ros.core.robot import get_robot\n"
            "robot, runs = get_robot(sys.argv[1]), int(sys.argv[2])\n"
            "dataset_from_poses(get_kind('3x3'), run_poses(3, 100, 0, 0, get_layout('wide'),"
            " robot))\n"
            "kinds = [get_kind(k) for k in ('3x3', '6x3', '6x6', '21x3', '30x3', '24x6')]\n"
            "kinds = [k for k in kinds if k.n_joints <= robot.dof]  # so101: 5 joints\n"
            "t = time.perf_counter()\n"
            "for run in range(runs):\n"
            "    poses = {k.n_joints: run_poses(k.n_joints, 20000, 0, run, None, robot)\n"
            "             for k in kinds}\n"
            "    for k in kinds:\n"
            "        dataset_from_poses(k, poses[k.n_joints])\n"
            "print(time.perf_counter() - t)\n")
    runs = 5 if q else 50
    for name in robot_names():
        try:
            walls = [float(subprocess.run([sys.executable, "-c", code, name, str(runs)],
                                          capture_output=True, text=True, check=True,
                                          env=ENV).stdout) for _ in range(1 if q else 2)]
        except subprocess.CalledProcessError as exc:
            row(f"{name}: data sets", (exc.stderr.strip().splitlines() or ["failed"])[-1][:60])
            continue
        row(f"{name}: data sets of the paper's kinds ({runs} runs), best",
            f"{min(walls):.2f} s", "<= 3 s" if runs == 50 else "")


ROS_TIME = re.compile(r"^\[\w+\] \[(\d+\.\d+)\] \[[^\]]*\]: (.*)$")
# what the restarted node's log says at each step of its rejoin
REJOIN_STEPS = {"learner": (("resumed from", "checkpoint read"),
                            ("continuing at stamp", "first trial served")),
                "target_publisher": (("resuming from", "progress log read"),
                                     ("peers matched", "first trial served"))}


def _node(node: str, folder: Path, log: str, **params) -> tuple[subprocess.Popen, Path]:
    cmd = [sys.executable, "-m", f"ssrl_ros.nodes.{node}", "--ros-args", "--params-file",
           str(ROOT / "config" / "params.yaml"), "-p", "kind:=3x3"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={v}"]
    path = folder / log
    with open(path, "wb") as out:
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                env=dict(ENV, PYTHONUNBUFFERED="1")), path


def rejoin(node: str, folder: Path, trials: int = 200_000) -> dict[str, float]:
    """Seconds from the restart of a SIGKILLed `node` (learner or target publisher) to each
    step its log names, in a running three-process graph with a checkpoint and a progress log:
    the first log line (imports and rclpy), reading its state, the first trial it serves."""
    args = {"reward": {},
            "learner": dict(checkpoint_path=folder / "learner.npz", checkpoint_every=100),
            "target_publisher": dict(trials=trials, progress_path=folder / "progress.log",
                                     reward_timeout_s=0.5)}
    procs = {n: _node(n, folder, f"{n}.log", **a)[0] for n, a in args.items()}
    try:
        time.sleep(8)  # started and some thousand trials in
        procs[node].kill()
        procs[node].wait()
        t0 = time.time()
        procs[node], log = _node(node, folder, f"{node}.again.log", **args[node])
        needles = [needle for needle, _ in REJOIN_STEPS[node]]
        deadline = time.monotonic() + 120
        while True:
            lines = [m.groups() for m in map(ROS_TIME.match, log.read_text().splitlines())
                     if m]
            if all(any(n in text for _, text in lines) for n in needles):
                break
            if time.monotonic() > deadline or procs[node].poll() is not None:
                raise RuntimeError(f"{node} did not rejoin:\n{log.read_text()[-2000:]}")
            time.sleep(0.1)
        steps = {"first log line": float(lines[0][0]) - t0}
        for needle, step in REJOIN_STEPS[node]:
            steps[step] = next(float(t) for t, text in lines if needle in text) - t0
        return steps
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(2)
                proc.wait(20)


def rejoin_rows(q: bool) -> None:
    """A killed node's restart: where the time to its first trial goes (median of rounds)."""
    import tempfile

    imports = [_time(lambda: subprocess.run(
        [sys.executable, "-c", "import ssrl_ros.nodes.learner"], env=ENV, check=True))
        for _ in range(3)]
    row("python -c 'import ssrl_ros.nodes.learner' (median of 3)",
        f"{statistics.median(imports):.2f} s")
    for node in REJOIN_STEPS:
        rounds = []
        for _ in range(1 if q else 3):
            with tempfile.TemporaryDirectory() as tmp:
                rounds.append(rejoin(node, Path(tmp)))
        for step in rounds[0]:
            target = "<= 1 s" if step == "first trial served" else ""
            row(f"{node} restarted: {step}",
                f"{statistics.median(r[step] for r in rounds):.2f} s", target)


SECTIONS = ("engine", "graph", "cli", "arms", "robots", "versus", "rejoin")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller budgets (a smoke run)")
    ap.add_argument("--only", choices=SECTIONS, help="one section: the batch engine (targets "
                    "1, 4), the learner step and the graph (targets 2, 3), the commands a "
                    "user waits for (experiment, report, sweep), the arms' cost to a "
                    "recorded graph alone (more pairs than the graph section), every robot's "
                    "data sets, this tree against --reference side by side (engine and "
                    "graph), or where a killed node's restart spends its time")
    ap.add_argument("--reference", default="HEAD~1", metavar="COMMIT",
                    help="the commit --only versus compares with (default: HEAD~1)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    print(f"  {'measure':58s} {'value':>22s}  target")
    peak = peak_flops()
    row("peak float64 matmul (2000x2000)", f"{peak / 1e9:.1f} GFLOP/s")
    name = "last_results.json" if args.only is None else f"last_results_{args.only}.json"
    try:
        if args.only in (None, "engine"):
            engine_rows(args.quick, peak)
        if args.only in (None, "cli"):
            cli_rows(args.quick)
        if args.only in (None, "graph"):
            graph_rows(args.quick)
        if args.only == "arms":
            arms_rows(args.quick)
        if args.only in (None, "robots"):
            robots_rows(args.quick)
        if args.only == "versus":
            versus_rows(args.quick, args.reference)
        if args.only in (None, "rejoin"):
            rejoin_rows(args.quick)
    finally:  # what was measured is kept, also when a later row fails
        (ROOT / "benchmarks" / name).write_text(json.dumps(
            {"machine": machine(), "rows": ROWS, "raw": RAW}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
