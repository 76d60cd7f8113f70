"""The target publisher's progress log: what a restarted trial clock needs to resume a run.

An append-only text file. Line 1 is `# ssrl_ros progress 1 <json header>` (kind, seed, run,
trials, phases). Then, per trial k, `s k stamp` is written *before* trial k is first sent and
`r k reward` when its reward arrives (again when a trial is sent again after a rewind), and
`w k start` when a learner's start (its `learner/resumed` stamp) is answered with trial k, before
the answer goes out: the clock goes on from trial k, and a restarted publisher does not answer
that start twice. `e k {json}` is an event of the run (a restart, a rewind) at trial k, so a
restarted publisher still knows, and re-publishes, the events of the processes before it. Every
line is flushed to the OS at once, so a killed process (SIGKILL) loses
nothing; a line cut short by a crash is ignored on reading.

On resume the publisher first re-sends the last rewarded trial (its reward is kept from the
log): a learner stopped at the same moment may not have received that reward yet (it learns it
now) or may be a trial ahead of the log (it answers with the action it kept). Then the first
trial without a reward goes out with its logged stamp (if it was sent), so the learner either
answers it as a re-send (no second update) or learns it for the first time; no trial is learned
twice and none is skipped.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataFileError

MAGIC = "# ssrl_ros progress 1 "


@dataclass
class Progress:
    stamps: np.ndarray  # int64 per trial, 0 = never sent
    rewards: np.ndarray  # float per trial, NaN = not rewarded
    next_trial: int  # where the clock goes on: after the last reward, or at the last rewind
    starts: set[int] = field(default_factory=set)  # the learner starts answered
    last_start: tuple[int, int] | None = None  # (trial, start) of the last answer
    events: list[dict] = field(default_factory=list)  # restarts, rewinds, in order


class ProgressLog:
    """Open with `ProgressLog.open(path, header, trials)`; then `sent` and `rewarded`."""

    def __init__(self, path: Path, file) -> None:
        self.path = path
        self._file = file

    @classmethod
    def open(cls, path: str | os.PathLike, header: dict, trials: int
             ) -> tuple[ProgressLog, Progress | None]:
        """Create the log, or read an existing one (which must be for the same run) and append
        to it. Returns the log and the progress read (None for a new log)."""
        path = Path(path)
        progress = None
        if path.exists() and path.stat().st_size > 0:
            progress = read_progress(path, header, trials)
            with open(path, "r+b") as raw:  # drop a line cut by a crash before appending
                data = raw.read()
                raw.truncate(data.rfind(b"\n") + 1)
            f = open(path, "a", encoding="utf-8")  # noqa: SIM115 - the log's, until close()
        else:  # new, or created by a process that died before writing the header
            path.parent.mkdir(parents=True, exist_ok=True)
            f = open(path, "w", encoding="utf-8")  # noqa: SIM115 - the log's, until close()
            f.write(MAGIC + json.dumps(header, sort_keys=True) + "\n")
            f.flush()
        return cls(path, f), progress

    def sent(self, trial: int, stamp: int) -> None:
        self._write(f"s {trial} {stamp}\n")

    def rewarded(self, trial: int, reward: float) -> None:
        self._write(f"r {trial} {reward!r}\n")

    def continued(self, trial: int, start: int) -> None:
        self._write(f"w {trial} {start}\n")

    def event(self, trial: int, values: dict) -> None:
        self._write(f"e {trial} {json.dumps(values, sort_keys=True)}\n")

    def _write(self, line: str) -> None:
        self._file.write(line)
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def read_progress(path: Path, header: dict, trials: int) -> Progress:
    """The stamps and rewards logged in `path`; DataFileError if it is not a progress log of
    this run (header mismatch) or is inconsistent."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{path}: cannot read the progress log ({exc})") from None
    lines = text.split("\n")
    if not lines[0].startswith(MAGIC):
        raise DataFileError(f"{path}: not an ssrl_ros progress log")
    try:
        logged = json.loads(lines[0][len(MAGIC):])
    except json.JSONDecodeError:
        raise DataFileError(f"{path}: damaged progress log header") from None
    if logged != json.loads(json.dumps(header, sort_keys=True)):
        diff = ", ".join(f"{k}: {logged.get(k)!r} (now {header.get(k)!r})"
                         for k in sorted(set(logged) | set(header))
                         if logged.get(k) != header.get(k))
        raise DataFileError(f"{path}: the progress log is of another run ({diff}); remove it "
                            f"or pass another progress_path")
    progress = Progress(np.zeros(trials, dtype=np.int64), np.full(trials, np.nan), 0)
    # the last element is what follows the final newline: empty, or a line cut by a crash
    for n, line in enumerate(lines[1:-1], start=2):
        try:
            _apply(progress, line, trials)
        except ValueError as exc:
            raise DataFileError(f"{path}:{n}: damaged progress record ({exc})") from None
    return progress


def _apply(progress: Progress, line: str, trials: int) -> None:
    """One record of the log (ValueError: not one)."""
    tag, k_text, value = line.split(" ", 2)
    k = int(k_text)
    if not 0 <= k <= trials or tag not in ("s", "r", "w", "e") or (k == trials and tag != "e"):
        raise ValueError(line)
    if tag == "e":
        try:
            progress.events.append(json.loads(value))
        except json.JSONDecodeError:
            raise ValueError(line) from None
    elif tag == "s":
        progress.stamps[k] = int(value)
    elif tag == "w":
        progress.next_trial = k
        progress.starts.add(int(value))
        progress.last_start = (k, int(value))
    elif progress.stamps[k] == 0:
        raise ValueError(f"a reward for trial {k} that was never sent")
    else:
        progress.rewards[k] = float(value)
        progress.next_trial = k + 1
