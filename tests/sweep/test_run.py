"""Sweeps on real Dask clusters on loopback: a `dask scheduler` with two `dask worker`
processes, and the LocalCluster default; results equal `ssrl experiment`'s, bit for bit."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from distributed import Client

from ssrl_ros.cli.main import main
from ssrl_ros.core.engine import ExperimentConfig
from ssrl_ros.errors import SsrlError
from ssrl_ros.report.results import SEGMENTS, error_segment_means, load_results, segment_means
from ssrl_ros.sweep.grid import parse_grid, points
from ssrl_ros.sweep.run import code_of, load_point, run_runs

GRID = ["--grid", "c_sigma=0.5,1", "--grid", "preset=adjacent,opposite"]
SMALL = ["--kinds", "6x6", "--rules", "SSin,RSnn", "--runs", "4", "--trials", "400"]
LOOPBACK = {"127.0.0.1", "::1"}


def dask(*args: str, log: Path) -> subprocess.Popen:
    with open(log, "wb") as f:
        return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=f,
                                stderr=subprocess.STDOUT, start_new_session=True)


def sweep_proc(*args: str, group: bool = False) -> subprocess.Popen:
    """`ssrl sweep` in a process (with `group`: in a process group of its own, as a terminal
    starts it, so that a Ctrl-C can reach all of it)."""
    return subprocess.Popen([sys.executable, "-m", "ssrl_ros", "sweep", "--quiet", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group)


def listening(pid: int) -> set[str]:
    """The addresses the process tree of `pid` listens on."""
    found = set()
    try:
        root = psutil.Process(pid)
        for p in [root] + root.children(recursive=True):
            for c in p.net_connections(kind="inet"):
                if c.status == psutil.CONN_LISTEN:
                    found.add(c.laddr.ip)
    except psutil.NoSuchProcess:
        pass
    return found


def wait_for(condition, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def point_files(out: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.npz")}


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two worker processes (no nannies: a killed worker stays dead), all on
    127.0.0.1, the dashboards too."""
    info = tmp_path / "scheduler.json"
    procs = [dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address",
                  "127.0.0.1:0", "--scheduler-file", str(info), log=tmp_path / "scheduler.log")]
    try:
        wait_for(info.exists, 60, "the scheduler")
        for i in range(2):
            procs.append(dask("worker", "--scheduler-file", str(info), "--host", "127.0.0.1",
                              "--dashboard-address", "127.0.0.1:0", "--nthreads", "1",
                              "--no-nanny", "--local-directory", str(tmp_path / f"w{i}"),
                              log=tmp_path / f"worker{i}.log"))
        with Client(scheduler_file=str(info), timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
            address = client.scheduler.address
        yield address, procs
    finally:
        for p in reversed(procs):  # the workers first: without a scheduler they linger
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(timeout=20)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


def test_a_sweep_on_a_cluster_equals_the_same_experiments(cluster, tmp_path, capsys):
    address, procs = cluster
    out = tmp_path / "sweep"
    assert main(["sweep", *GRID, *SMALL, "--scheduler", address, "--chunk", "1",
                 "--out", str(out), "--quiet"]) == 0
    assert "4 points: 0 done before, 4 computed" in capsys.readouterr().out
    for pid in (p.pid for p in procs):
        assert listening(pid) <= LOOPBACK, listening(pid)

    base = ExperimentConfig(kinds=["6x6"], rules=["SSin", "RSnn"], runs=4, trials=400)
    with open(out / "sweep.csv") as f:
        sweep_rows = list(csv.DictReader(f))
    for point in points(parse_grid(GRID[1::2]), base):
        c_sigma, preset = point.values["c_sigma"], point.values["preset"]
        exp = tmp_path / f"exp-{c_sigma}-{preset}"
        assert main(["experiment", *SMALL, "--c-sigma", str(c_sigma), "--preset", preset,
                     "--permutations", "0", "--out", str(exp), "--quiet"]) == 0
        res = load_results(exp / "rewards.npz")
        seg = segment_means(res.rewards["6x6"])
        err = error_segment_means(res.errors["6x6"], res.trials, res.error_every)
        got = load_point(out, point)
        for i, s in enumerate(SEGMENTS):  # bit for bit
            np.testing.assert_array_equal(got.rewards["6x6"][..., i], seg[s])
            np.testing.assert_array_equal(got.errors["6x6"][..., i], err[s])
        with open(exp / "table2.csv") as f:
            table = [dict(r, c_sigma=f"{c_sigma}", preset=preset) for r in csv.DictReader(f)]
        mine = [r for r in sweep_rows if r["c_sigma"] == f"{c_sigma}" and r["preset"] == preset]
        assert sorted(mine, key=str) == sorted(table, key=str) and len(mine) == 6

    capsys.readouterr()
    assert main(["sweep", *GRID, *SMALL, "--scheduler", address, "--out", str(out),
                 "--quiet"]) == 0
    assert "4 points: 4 done before, 0 computed" in capsys.readouterr().out


def test_a_sweeps_baselines_are_the_experiments_and_shared_where_they_can_be(cluster, tmp_path,
                                                                           capsys):
    """--baselines constant,supervised,shuffled: every point keeps the baselines' per-run
    segment means on its runs, bit for bit those of `ssrl experiment --baselines`; the
    references (constant, supervised) do not depend on the rules' rates, so points that
    differ only in those share them; the twins are each point's own."""
    from ssrl_ros.sweep.run import reference_config

    address, _ = cluster
    out = tmp_path / "sweep"
    grid = ["--grid", "eta_w=0.5,2", "--grid", "hidden_units=0,5"]
    assert main(["sweep", *grid, *SMALL, "--scheduler", address, "--out", str(out), "--quiet",
                 "--baselines", "constant,supervised,shuffled"]) == 0
    base = ExperimentConfig(kinds=["6x6"], rules=["SSin", "RSnn"], runs=4, trials=400)
    got = {(p.values["eta_w"], p.values["hidden_units"]): load_point(
        out, p, ("constant", "supervised", "shuffled")) for p in points(parse_grid(grid[1::2]),
                                                                        base)}
    exp = tmp_path / "exp"
    assert main(["experiment", *SMALL, "--eta-w", "2", "--hidden-units", "5", "--permutations",
                 "0", "--baselines", "constant,supervised,shuffled", "--out", str(exp),
                 "--quiet"]) == 0
    res = load_results(exp / "rewards.npz")
    for name in ("constant", "supervised", "shuffled_SSin", "shuffled_RSnn"):
        seg = segment_means(res.baselines[name]["6x6"][None])
        for i, s in enumerate(SEGMENTS):
            np.testing.assert_array_equal(got[(2.0, 5)].baselines[name]["6x6"][:, i], seg[s][0])
    same = got[(0.5, 5)].baselines, got[(2.0, 5)].baselines
    np.testing.assert_array_equal(same[0]["supervised"]["6x6"], same[1]["supervised"]["6x6"])
    assert not np.array_equal(same[0]["shuffled_SSin"]["6x6"], same[1]["shuffled_SSin"]["6x6"])
    other_h = got[(2.0, 0)].baselines
    assert not np.array_equal(other_h["supervised"]["6x6"], same[1]["supervised"]["6x6"])
    np.testing.assert_array_equal(other_h["constant"]["6x6"], same[1]["constant"]["6x6"])
    shared = {json.dumps(reference_config(p.config.to_dict(), "supervised"), sort_keys=True)
              for p in points(parse_grid(grid[1::2]), base)}
    assert len(shared) == 2  # one supervised reference per H, not per point
    text = (out / "sweep.md").read_text()
    assert "## Does a rule use its input?" in text and "## Diagnostics" in text
    capsys.readouterr()
    assert main(["readings", str(out)]) == 0
    listed = capsys.readouterr().out
    readings = [x for x in listed.splitlines() if x.startswith("| sweep: eta_w=")]
    assert len(readings) == 4 and "cells are more than 1.5 points" in listed
    assert main(["readings", str(tmp_path)]) == 2
    assert "is not a sweep folder" in capsys.readouterr().err


def test_a_killed_worker_and_an_interrupt_lose_no_finished_point(cluster, tmp_path):
    address, procs = cluster
    out = tmp_path / "sweep"
    args = ["--grid", "c_sigma=0.25,0.5,0.75,1,1.25,1.5,1.75,2", "--kinds", "3x3,6x6",
            "--runs", "4", "--trials", "10000", "--chunk", "1", "--scheduler", address,
            "--out", str(out)]
    proc = sweep_proc(*args)
    try:
        wait_for(lambda: point_files(out), 120, "the first point")
        os.kill(procs[1].pid, signal.SIGKILL)  # a worker dies: its work goes to the other
        procs[1].wait(timeout=10)
        first = wait_for(lambda: len(point_files(out)) >= 2 and point_files(out), 120,
                         "a point after the kill")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "the same command computes those" in err
    kept = point_files(out)
    assert len(kept) < 8 and all(kept[name] == t for name, t in first.items())

    again = sweep_proc(*args)
    stdout, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert f"8 points: {len(kept)} done before, {8 - len(kept)} computed" in stdout
    final = point_files(out)
    assert len(final) == 8 and all(final[name] == t for name, t in kept.items())
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8 * 2 * 8 * 3  # points x kinds x rules x segments


def test_the_local_cluster_stays_on_loopback_a_ctrl_c_and_a_rerun(tmp_path):
    """The default cluster: every listening socket on loopback; a Ctrl-C to the whole process
    group (workers too) ends it cleanly; the same command finishes; once more does nothing."""
    out = tmp_path / "sweep"
    # points of a second or so: the Ctrl-C comes well before the last is done
    args = ["--grid", "c_sigma=0.5,1,1.5", "--grid", "preset=adjacent,opposite", "--runs", "4",
            "--trials", "20000", "--chunk", "1", "--workers", "2", "--out", str(out)]
    seen: set[str] = set()
    proc = sweep_proc(*args, group=True)
    try:
        def first_point():
            seen.update(listening(proc.pid))
            return point_files(out)

        wait_for(first_point, 120, "the first point")
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
    kept = point_files(out)
    assert 1 <= len(kept) < 6

    again = sweep_proc(*args)
    try:
        while again.poll() is None:
            seen |= listening(again.pid)
            time.sleep(0.05)
        stdout, err = again.communicate(timeout=60)
    finally:
        if again.poll() is None:
            again.kill()
    assert again.returncode == 0, err
    assert seen and seen <= LOOPBACK, seen  # the scheduler, workers and dashboards
    assert f"6 points: {len(kept)} done before, {6 - len(kept)} computed" in stdout
    assert {p.name for p in out.iterdir()} == {"points", "sweep.csv", "sweep.md", "heatmap.png"}
    assert (out / "heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    files = point_files(out)
    assert all(files[name] == t for name, t in kept.items())

    third = sweep_proc(*args)
    stdout, err = third.communicate(timeout=120)
    assert third.returncode == 0, err
    assert "6 points: 6 done before, 0 computed" in stdout and point_files(out) == files


def test_the_dashboard_is_served_on_loopback_and_shown(tmp_path, capsys):
    """The local cluster's dashboard (bokeh) answers on 127.0.0.1; the sweep shows its link."""
    import urllib.request

    from ssrl_ros.sweep.run import connect, dashboard_link

    with connect(None, 1) as client:
        link = dashboard_link(client)
        assert link and link.startswith("http://127.0.0.1:"), link
        with urllib.request.urlopen(link, timeout=30) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
    assert main(["sweep", "--grid", "c_sigma=0.5", "--kinds", "3x3", "--rules", "SSin",
                 "--runs", "1", "--trials", "100", "--workers", "1", "--out",
                 str(tmp_path)]) == 0
    assert "ssrl sweep: dashboard http://127.0.0.1:" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--grid", "gamma=1,2"], "unknown grid axis 'gamma'"),
    (["--grid", "c_sigma=0.5", "--workers", "0"], "--workers must be >= 1"),
    (["--grid", "c_sigma=0.5", "--chunk", "0"], "--chunk must be >= 1"),
    (["--grid", "c_sigma=0.5", "--runs", "0"], "runs"),
    (["--grid", "c_sigma=0.5", "--heatmap", "lambda"], "--heatmap takes"),
    (["--grid", "c_sigma=0.5", "--scheduler", "tcp://127.0.0.1:1"], "cannot reach a Dask"),
    (["--grid", "c_sigma=0.5", "--scheduler", "foo"], "--scheduler expects tcp://HOST:PORT"),
])
def test_bad_sweep_options_are_one_line_on_stderr(args, message, tmp_path, capsys):
    assert main(["sweep", *args, "--out", str(tmp_path / "s"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) <= 2


def test_an_unusable_out_or_point_file_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["sweep", "--grid", "c_sigma=0.5", "--out", str(tmp_path / "file"),
                 "--quiet"]) == 2
    assert "cannot make the folder" in capsys.readouterr().err
    args = ["sweep", "--grid", "c_sigma=0.5", "--kinds", "3x3", "--rules", "SSin", "--runs",
            "2", "--trials", "100", "--workers", "1", "--out", str(tmp_path / "s"), "--quiet"]
    assert main(args) == 0
    (point,) = (tmp_path / "s" / "points").glob("*.npz")
    point.write_bytes(b"not a point")
    capsys.readouterr()
    assert main(args) == 1
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert "not a readable sweep point" in lines[0] and len(lines) == 1


def test_a_point_of_other_code_is_computed_again(tmp_path, capsys):
    """A point file records the digests of the core's and the rules' sources that computed
    it: after an edit of an equation, the sweep computes it again rather than reuse it."""
    import json

    args = ["sweep", "--grid", "c_sigma=0.5", "--kinds", "3x3", "--rules", "SSin", "--runs",
            "2", "--trials", "100", "--workers", "1", "--out", str(tmp_path), "--quiet"]
    assert main(args) == 0
    (point,) = (tmp_path / "points").glob("*.npz")
    with np.load(point) as data:
        arrays = dict(data)
    meta = json.loads(str(arrays.pop("meta")))
    assert meta["code"] == code_of(meta["config"])
    np.savez(point, meta=np.array(json.dumps(dict(meta, code="older:SSin@0"))), **arrays)
    capsys.readouterr()
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert "1 computed by other code, computed again" in err
    assert "1 points: 0 done before, 1 computed" in out
    with np.load(point) as data:
        assert json.loads(str(data["meta"]))["code"] == meta["code"]


def test_the_code_of_a_point_covers_the_arm_and_the_data_sets(tmp_path):
    """The same package with the same configuration gives the same code, wherever it is
    installed; an edited arm (config/puma560.yaml) gives another."""
    import shutil

    from ssrl_ros.config import config_dir

    def code(config_folder: Path) -> str:
        env = dict(os.environ, SSRL_CONFIG_DIR=str(config_folder))
        return subprocess.run([sys.executable, "-c", "from ssrl_ros.sweep.run import code_of; "
                               "print(code_of({'rules': ['SSin']}))"], env=env, check=True,
                              capture_output=True, text=True).stdout.strip()

    same, edited = tmp_path / "same", tmp_path / "edited"
    shutil.copytree(config_dir(), same)
    shutil.copytree(config_dir(), edited)
    arm = (edited / "puma560.yaml").read_text()
    (edited / "puma560.yaml").write_text(arm.replace("0.4318", "0.4319", 1))
    assert arm != (edited / "puma560.yaml").read_text()
    assert code(same) == code_of({"rules": ["SSin"]}) != code(edited)


def test_a_worker_of_other_code_is_an_error():
    config = ExperimentConfig(kinds=["3x3"], rules=["SSin"], runs=1, trials=40).to_dict()
    with pytest.raises(SsrlError, match="a worker runs other code than this client"):
        run_runs(config, [0], code="older:SSin@0")
    assert set(run_runs(config, [0], code=code_of(config))) == {"3x3"}


def _fails_on_a_worker():
    raise ModuleNotFoundError("No module named 'ssrl_ros'")


def test_a_workers_error_is_one_sweep_error():
    from distributed import LocalCluster

    from ssrl_ros.sweep.run import _results

    with (LocalCluster(n_workers=1, processes=False, protocol="tcp", host="127.0.0.1",
                       dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client,
          pytest.raises(SsrlError, match=r"failed on a worker \(c_sigma=1\): "
                                         r"ModuleNotFoundError: No module named 'ssrl_ros'")):
        _results([client.submit(_fails_on_a_worker)], "c_sigma=1")


def test_a_worker_without_a_rules_package_says_to_install_it():
    config = ExperimentConfig(kinds=["3x3"], rules=["SSin"], runs=1, trials=100).to_dict()
    config["rules"] = ["XNotInstalled"]
    with pytest.raises(SsrlError, match="a worker does not know a rule of this sweep .*unknown "
                                        "rule 'XNotInstalled'.*install the rule's package"):
        run_runs(config, [0])
