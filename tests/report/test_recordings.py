from pathlib import Path

import numpy as np

from ssrl_ros.io.recording import RecordedRun
from ssrl_ros.report.recordings import happenings


def run_with(actions: np.ndarray, rewards: np.ndarray, **extra) -> RecordedRun:
    n = len(rewards)
    return RecordedRun(path=Path("r.mcap"), stamps=np.arange(1, n + 1), position=np.zeros((n, 3)),
                       quaternion=np.zeros((n, 4)), joints=np.zeros((n, 3)), actions=actions,
                       rewards=rewards, kind="3x3", change=n // 2, **extra)


def test_a_complete_run_says_nothing():
    assert happenings(run_with(np.zeros((4, 3)), np.ones(4))) == []


def test_what_was_not_recorded_is_counted():
    actions = np.zeros((5, 3))
    actions[0] = np.nan  # trial 0's action missed, e.g. by a recorder its writer had not matched
    rewards = np.array([1.0, np.nan, np.nan, 0.5, 0.5])
    said = happenings(run_with(actions, rewards, progress={"trials": "8", "resends": "2"}))
    assert said == ["3 of 8 trials not recorded",
                    "1 of the 5 trials recorded without their action",
                    "2 of the 5 trials recorded without their reward",
                    "re-sends 2"]
