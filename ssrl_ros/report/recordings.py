"""Reports on recordings: reward per trial (smoothed) with the change and rule swaps marked, a
Table-II-style summary per recording, a comparison figure, the reward node's position error,
and both arms at a few trials (report/arm.py). Reads MCAP through mcap-ros2-support only (works
without ROS)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..io.recording import RecordedRun
from .render import smooth
from .results import SEGMENTS, segment_slices


def summary_rows(run: RecordedRun) -> dict[str, float]:
    r = run.rewards
    out = {seg: float(np.nanmean(r[sl])) if np.isfinite(r[sl]).any() else float("nan")
           for seg, sl in segment_slices(run.trials).items()}
    out["position_error_m"] = run.position_error_m
    return out


def happenings(run: RecordedRun) -> list[str]:
    """What happened to the run besides its trials, one sentence each: the trial clock's events
    (restarts, rewinds), the nodes' starts, the recorder's parts and what they lost, re-sends,
    repeated messages and drops."""
    lines = [e["text"] for e in run.events if "text" in e]
    for node, n in sorted(run.starts.items()):
        if n > 1:
            lines.append(f"{node} started {n} times ({n - 1} restarts)")
    if len(run.parts) > 1:
        lines.append(f"the recorder restarted {len(run.parts) - 1} times: "
                     f"{len(run.parts)} files")
    for part in run.parts:
        if part.cut:
            lost = f", its last {part.unread} bytes unreadable" if part.unread else ""
            lines.append(f"{part.path.name} was cut short (its recorder killed): readable up to "
                         f"its last whole chunk, {part.messages} messages{lost}")
    expected = int(run.progress.get("trials", 0) or 0)
    if expected > run.trials:
        lines.append(f"{expected - run.trials} of {expected} trials not recorded")
    for what, values in (("action", run.actions), ("reward", run.rewards)):
        missing = int(np.isnan(values.reshape(len(values), -1)).any(axis=1).sum()) if len(
            values) else 0
        if missing:
            lines.append(f"{missing} of the {run.trials} trials recorded without their {what}")
    if run.repeats:
        lines.append("messages of trials sent again (one per trial stamp is used): "
                     + ", ".join(f"{t} {n}" for t, n in sorted(run.repeats.items())))
    counted = {"re-sends": run.progress.get("resends", "0"),
               "trials sent again after rewinds": run.progress.get("rewound_trials", "0"),
               "dropped by the trial clock": run.progress.get("dropped_total", "0")}
    said = [f"{name} {n}" for name, n in counted.items() if n not in ("0", "")]
    if said:
        lines.append(", ".join(said))
    return lines


def _plot(ax, run: RecordedRun, label: str) -> None:
    window = max(1, run.trials // 200)
    r = np.nan_to_num(run.rewards, nan=np.nanmean(run.rewards))
    ax.plot(np.arange(run.trials), smooth(r, window), label=label, linewidth=1.1)


def write_recording_report(runs: list[RecordedRun], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    names = [run.path.stem for run in runs]
    with open(out / "summary.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["recording", "kind", "trials", "rules", *SEGMENTS, "position_error_m"])
        for name, run in zip(names, runs, strict=True):
            s = summary_rows(run)
            w.writerow([name, run.kind or "", run.trials,
                        " ".join(f"{t}:{r}" for t, r in run.swaps),
                        *(f"{s[k]:.6f}" for k in SEGMENTS), f"{s['position_error_m']:.6f}"])
    written.append(out / "summary.csv")
    lines = ["# Recordings", "", "| recording | kind | trials | rules (from trial) | entire | "
             "pre-change last 10 % | post-change last 10 % | mean position error |",
             "|---|---|---|---|---|---|---|---|"]
    for name, run in zip(names, runs, strict=True):
        s = summary_rows(run)
        rules = ", ".join(f"{r} ({t})" for t, r in run.swaps) or "?"
        lines.append(f"| {name} | {run.kind or '?'} | {run.trials} | {rules} | "
                     + " | ".join(f"{100 * s[k]:.2f} %" for k in SEGMENTS)
                     + f" | {s['position_error_m'] * 1000:.1f} mm |")
        missing = int(np.isnan(run.rewards).sum())
        if missing:
            lines.append(f"|  | ({missing} trials without a recorded reward) | | | | | | |")
    for name, run in zip(names, runs, strict=True):
        said = happenings(run)
        if said:
            lines += ["", f"## What happened in {name}", ""] + [f"- {x}" for x in said]
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    written.append(out / "summary.md")
    for name, run in zip(names, runs, strict=True):
        fig, ax = plt.subplots(figsize=(8, 3.6))
        _plot(ax, run, name)
        ax.axvline(run.change, color="k", linestyle=":", linewidth=0.9, label="change")
        for t, rule in run.swaps[1:]:
            ax.axvline(t, color="tab:red", linestyle="--", linewidth=0.9)
            ax.text(t, 0.02, f" {rule}", color="tab:red", transform=ax.get_xaxis_transform())
        ax.set_xlabel("trial")
        ax.set_ylabel("reward (moving average)")
        ax.set_title(f"{name}: {run.kind or ''} {run.swaps[0][1] if run.swaps else ''}")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f"rewards_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    from ..core.robot import puma560, urdf_robot
    from .arm import write_arm_figure

    for name, run in zip(names, runs, strict=True):
        # the arm the run moved: its recorded URDF (a recording without one: the PUMA)
        robot = urdf_robot(run.urdf, f"{run.path}'s /robot_description") if run.urdf \
            else puma560()
        if write_arm_figure(out / f"arms_{name}.png", run, robot):
            written.append(out / f"arms_{name}.png")
    if len(runs) > 1:
        fig, ax = plt.subplots(figsize=(8, 4))
        for name, run in zip(names, runs, strict=True):
            _plot(ax, run, name)
        ax.axvline(runs[0].change, color="k", linestyle=":", linewidth=0.9)
        ax.set_xlabel("trial")
        ax.set_ylabel("reward (moving average)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "comparison.png", dpi=110)
        plt.close(fig)
        written.append(out / "comparison.png")
    return written
