"""A sweep on Dask `distributed`: each point's runs as work units on a cluster's workers, each
finished point written at once (ROS-free).

By default a LocalCluster on this machine (127.0.0.1 only, the dashboards too), one worker
process per core; with `scheduler` an existing cluster (`dask scheduler`, `dask worker`). A work
unit is (point, some of its runs): the worker runs every kind and rule of those runs
(`engine.simulate_run`) and sends back only their per-run segment means, of rewards and of
position errors. When a point has all its runs it is written to `points/<key>.npz`, so a sweep
started again with the same grid and options computes only the points that are missing, and an
interrupted one loses at most the points in flight.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import math
import os
import re
import signal
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..config import load_yaml
from ..core.engine import ERROR_EVERY, ExperimentConfig, run_experiment
from ..core.jit import CORE_DIGEST
from ..core.rules import lanes_key
from ..errors import DataFileError, SsrlError, UsageError
from ..report import results as report_results
from ..report.results import SEGMENTS, error_segment_means, segment_means, stored
from .grid import Point

POINT_FORMAT = "ssrl_ros.sweep-point/1"


def code_of(config: dict) -> str:
    """What computes a point: digests of the core's sources, of the arm's and the data sets'
    configuration, of the code that reduces runs to a point's numbers, and of its rules'
    functions. A point written by other code is computed again; a worker with other code is
    an error."""
    return f"{CORE_DIGEST}:{_inputs_digest()}:{lanes_key(config['rules'])}"


@functools.lru_cache(maxsize=None)
def _inputs_digest() -> str:
    digest = hashlib.sha256()
    for name in ("puma560.yaml", "datasets.yaml"):
        digest.update(json.dumps(load_yaml(name), sort_keys=True, default=str).encode())
    for path in (report_results.__file__, __file__):
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()[:12]


def run_runs(config: dict, runs: list[int], code: str | None = None
             ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """On a worker: every kind and rule of `config` (ExperimentConfig.to_dict) on `runs`; per
    kind, the per-run segment means of the rewards and of the position errors (m), each
    (rules, len(runs), segments), as `ssrl experiment` computes them from what it stores.
    `code`: the client's `code_of(config)`, which must be the worker's."""
    if code is not None and code != code_of(config):
        raise SsrlError(f"a worker runs other code than this client (code {code_of(config)}, "
                        f"not {code}): install the same ssrl_ros, configuration and rules on "
                        "the workers")
    cfg = ExperimentConfig.from_dict(config)
    errors: dict[str, np.ndarray] = {}
    rewards = run_experiment(cfg, workers=1, errors=errors, runs=runs)
    result = {}
    for kind in cfg.kinds:
        seg = segment_means(stored(rewards.pop(kind)))
        err = error_segment_means(errors[kind], cfg.trials, ERROR_EVERY)
        result[kind] = (np.stack([seg[s] for s in SEGMENTS], axis=-1),
                        np.stack([err[s] for s in SEGMENTS], axis=-1))
    return result


def warm_up(config: dict, code: str) -> bool:
    """On one worker before the others start: compile the kernels of the config's rules (one
    lane kernel per set of rules) into numba's disk cache, from which the workers load them."""
    run_runs(dict(config, runs=1, trials=40), [0], code)
    return True


@dataclass
class PointResult:
    """A finished point: its per-run segment means, (rules, runs, segments) per kind."""

    point: Point
    rewards: dict[str, np.ndarray]
    errors: dict[str, np.ndarray]


def point_path(out: Path, point: Point) -> Path:
    return out / "points" / f"{point.key}.npz"


def save_point(out: Path, result: PointResult) -> None:
    """Write the point's file atomically (a temporary, then a rename)."""
    path = point_path(out, result.point)
    path.parent.mkdir(parents=True, exist_ok=True)
    config = result.point.config.to_dict()
    meta = {"format": POINT_FORMAT, "values": result.point.values, "config": config,
            "segments": list(SEGMENTS), "code": code_of(config)}
    arrays = {f"rewards_{k}": v for k, v in result.rewards.items()}
    arrays.update({f"errors_{k}": v for k, v in result.errors.items()})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "wb") as f:  # a name of its own: two sweeps in one folder don't collide
        np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)


def load_point(out: Path, point: Point) -> PointResult | None:
    """The point's file, if there is one for this very experiment computed by this code
    (`code_of`); None if there is none, or one of other code (the point is computed again)."""
    path = point_path(out, point)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            config = point.config.to_dict()
            if meta.get("format") != POINT_FORMAT or meta["config"] != config:
                raise DataFileError(f"{path}: not this sweep's point ({point.label()})")
            if meta.get("code") != code_of(config):
                return None
            kinds = point.config.kinds
            return PointResult(point, {k: data[f"rewards_{k}"] for k in kinds},
                               {k: data[f"errors_{k}"] for k in kinds})
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        raise DataFileError(f"{path}: not a readable sweep point (remove it and the sweep "
                            "computes that point again)") from None


def load_points(out: Path, points: list[Point]) -> dict[str, PointResult | None]:
    """Per point key, its finished result or None (`load_point`)."""
    return {p.key: load_point(out, p) for p in points}


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None) -> Iterator:
    """A distributed Client: of the cluster at `scheduler`, or of a LocalCluster on
    127.0.0.1 with `workers` worker processes (default: one per core) of one thread each."""
    from distributed import Client, LocalCluster

    if scheduler:
        if not re.fullmatch(r"(\w+://)?(\[[0-9a-fA-F:]+\]|[^\s:/\[\]]+):\d+", scheduler):
            raise UsageError(f"--scheduler expects tcp://HOST:PORT, got {scheduler!r}")
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"cannot reach a Dask scheduler at {scheduler} ({exc})") from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    # the workers start ignoring SIGINT: Ctrl-C in a terminal reaches the whole process group,
    # and only this process should answer it (cancel, close the cluster, say what was kept)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address="127.0.0.1:0",
                               # without it, distributed 2024.1 still listens on 0.0.0.0
                               worker_dashboard_address="127.0.0.1:0",
                               silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, previous)
    with cluster, Client(cluster) as client:
        yield client


def dashboard_link(client) -> str | None:
    """The dashboard's address, if the cluster serves one (it needs bokeh)."""
    import importlib.util

    if importlib.util.find_spec("bokeh") is None:
        return None
    return getattr(client, "dashboard_link", None)


@dataclass
class SweepRun:
    """What a sweep did: the points already there, the ones it computed, the ones it did not
    finish when it was interrupted (in flight or not started)."""

    results: list[PointResult] = field(default_factory=list)  # in the grid's order
    reused: int = 0
    computed: int = 0
    unfinished: int = 0


Progress = Callable[[int, int], None]  # (runs just finished, points finished so far)


def run_sweep(points: list[Point], out: Path, scheduler: str | None = None,
              workers: int | None = None, chunk: int | None = None,
              progress: Progress | None = None, on_client: Callable | None = None,
              done: dict[str, PointResult | None] | None = None) -> SweepRun:
    """Every point not in `out/points` yet, on the cluster; see the module docstring.
    `on_client(client)` is called once connected (e.g. to show the dashboard's address);
    `done`: `load_points(out, points)`, if the caller has read them already.
    A worker's error is an SsrlError naming the point; the points written before it stay."""
    done = dict(load_points(out, points) if done is None else done)
    todo = [p for p in points if done[p.key] is None]
    sweep = SweepRun(reused=len(points) - len(todo))
    if todo:
        try:
            with connect(scheduler, workers) as client:
                if on_client is not None:
                    on_client(client)
                _compute(client, todo, out, chunk, done, sweep, progress)
        except KeyboardInterrupt:  # in start-up, warm-up, the points or shut-down
            pass  # what was finished is written; sweep.unfinished says what was not
    sweep.unfinished = sum(done[p.key] is None for p in points)
    sweep.results = [done[p.key] for p in points if done[p.key] is not None]
    return sweep


def _compute(client, todo: list[Point], out: Path, chunk: int | None, done: dict,
             sweep: SweepRun, progress: Progress | None) -> None:
    """The work units of `todo` on the client's cluster, each point written when complete."""
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info()["workers"]))
    per_unit = chunk or max(1, math.ceil(todo[0].config.runs / n_workers))
    rule_sets = {tuple(p.config.rules): p.config.to_dict() for p in todo}
    _results([client.submit(warm_up, cfg, code_of(cfg), pure=False)
              for cfg in rule_sets.values()], "warming up the kernels")
    pending: dict = {}  # future -> (point, first run, runs)
    for i, p in enumerate(todo):  # the grid's order first: points finish one by one
        cfg = p.config.to_dict()
        for first in range(0, p.config.runs, per_unit):
            runs = list(range(first, min(first + per_unit, p.config.runs)))
            future = client.submit(run_runs, cfg, runs, code_of(cfg), pure=False,
                                   priority=len(todo) - i)
            pending[future] = (p, first, len(runs))
    parts: dict[str, dict[int, dict]] = {p.key: {} for p in todo}
    left = {p.key: p.config.runs for p in todo}
    try:
        for future in as_completed(list(pending)):
            point, first, n_runs = pending.pop(future)
            parts[point.key][first] = _results([future], point.label())[0]
            left[point.key] -= n_runs
            if left[point.key] == 0:
                done[point.key] = _assemble(point, parts.pop(point.key))
                save_point(out, done[point.key])
                sweep.computed += 1
            if progress is not None:
                progress(n_runs, sweep.computed)
    finally:
        client.cancel(list(pending))


def _results(futures: list, what: str) -> list:
    """The futures' results; a worker's exception (the package missing on a worker, a worker
    killed again and again, ...) as one SsrlError line."""
    try:
        return [f.result() for f in futures]
    except (KeyboardInterrupt, SsrlError):
        raise
    except Exception as exc:  # raised on a worker, of any type
        raise SsrlError(f"the sweep failed on a worker ({what}): {type(exc).__name__}: "
                        f"{exc}") from None


def _assemble(point: Point, parts: dict[int, dict]) -> PointResult:
    """The point's chunks of runs, in run order."""
    order = sorted(parts)
    kinds = point.config.kinds
    return PointResult(point,
                       {k: np.concatenate([parts[f][k][0] for f in order], axis=1)
                        for k in kinds},
                       {k: np.concatenate([parts[f][k][1] for f in order], axis=1)
                        for k in kinds})
