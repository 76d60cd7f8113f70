import math

import numpy as np
import pytest

from ssrl_ros.errors import DataFileError
from ssrl_ros.io.progress_log import ProgressLog, read_progress

HEADER = {"kind": "6x6", "seed": 3, "run": 0, "trials": 5}


def test_round_trip_and_resume_point(tmp_path):
    path = tmp_path / "p.log"
    log, progress = ProgressLog.open(path, HEADER, 5)
    assert progress is None
    log.sent(0, 1000)
    log.rewarded(0, 0.125)
    log.sent(1, 1001)
    log.rewarded(1, 1 / 3)
    log.sent(2, 1005)  # sent, reward never came
    log.close()
    log2, p = ProgressLog.open(path, HEADER, 5)  # appends from here on
    assert p.stamps.tolist() == [1000, 1001, 1005, 0, 0]
    assert p.rewards[:2].tolist() == [0.125, 1 / 3]  # exact round trip of the floats
    assert math.isnan(p.rewards[2]) and p.next_trial == 2
    log2.rewarded(2, 0.5)
    log2.close()
    assert read_progress(path, HEADER, 5).next_trial == 3


def test_a_line_cut_by_a_crash_is_ignored(tmp_path):
    path = tmp_path / "p.log"
    log, _ = ProgressLog.open(path, HEADER, 5)
    log.sent(0, 7)
    log.rewarded(0, 0.9)
    log.close()
    with open(path, "a") as f:
        f.write("s 1 12")  # no newline: the process died mid-write
    p = read_progress(path, HEADER, 5)
    assert p.stamps.tolist() == [7, 0, 0, 0, 0] and p.next_trial == 1
    # resumed, appended to, and resumed again (the cut line must not swallow the next one)
    log2, p2 = ProgressLog.open(path, HEADER, 5)
    assert p2.next_trial == 1
    log2.sent(1, 13)
    log2.rewarded(1, 0.25)
    log2.close()
    p3 = read_progress(path, HEADER, 5)
    assert p3.stamps.tolist()[:2] == [7, 13] and p3.next_trial == 2


def test_an_empty_file_gets_a_header(tmp_path):
    path = tmp_path / "p.log"
    path.write_text("")  # the process died between creating the file and its header
    log, progress = ProgressLog.open(path, HEADER, 5)
    log.close()
    assert progress is None and read_progress(path, HEADER, 5).next_trial == 0


def test_a_complete_log(tmp_path):
    path = tmp_path / "p.log"
    log, _ = ProgressLog.open(path, HEADER, 2)
    for k in range(2):
        log.sent(k, 10 + k)
        log.rewarded(k, 0.5)
    log.close()
    assert read_progress(path, HEADER, 2).next_trial == 2


def test_a_rewind_moves_the_resume_point_back_and_names_the_start(tmp_path):
    """A learner's start answered with trial 1 ("w"): the clock goes on from there although
    trials 1 and 2 have rewards; their rewards, logged again, move it on one at a time."""
    path = tmp_path / "p.log"
    log, _ = ProgressLog.open(path, HEADER, 5)
    for k in range(3):
        log.sent(k, 10 + k)
        log.rewarded(k, 0.5)
    log.continued(1, 777)
    log.close()
    p = read_progress(path, HEADER, 5)
    assert p.next_trial == 1 and p.starts == {777} and p.rewards[:3].tolist() == [0.5] * 3
    log2, _ = ProgressLog.open(path, HEADER, 5)
    log2.rewarded(1, 0.5)
    log2.close()
    assert read_progress(path, HEADER, 5).next_trial == 2


@pytest.mark.parametrize("content, message", [
    ("hello\n", "not an ssrl_ros progress log"),
    ('# ssrl_ros progress 1 {"kind": "3x3", "run": 0, "seed": 3, "trials": 5}\n',
     "another run (kind: '3x3' (now '6x6'))"),
    ('# ssrl_ros progress 1 {"kind": "6x6", "run": 0, "seed": 3, "trials": 5}\nr 0 0.5\n',
     "never sent"),
    ('# ssrl_ros progress 1 {"kind": "6x6", "run": 0, "seed": 3, "trials": 5}\ns 9 1\n',
     ":2: damaged"),
    ("# ssrl_ros progress 1 {nope\n", "damaged progress log header"),
])
def test_bad_logs_give_one_clear_error(tmp_path, content, message):
    path = tmp_path / "p.log"
    path.write_text(content)
    with pytest.raises(DataFileError) as info:
        ProgressLog.open(path, HEADER, 5)
    assert message in str(info.value)
    assert path.read_text() == content  # nothing appended to a log that was refused


def test_stamps_are_int64(tmp_path):
    path = tmp_path / "p.log"
    log, _ = ProgressLog.open(path, HEADER, 5)
    log.sent(0, 2**62)
    log.close()
    assert read_progress(path, HEADER, 5).stamps.dtype == np.int64
    assert read_progress(path, HEADER, 5).stamps[0] == 2**62


def test_events_survive_the_process_that_logged_them(tmp_path):
    path = tmp_path / "p.log"
    log, _ = ProgressLog.open(path, HEADER, 5)
    log.sent(0, 7)
    first = {"event": "resumed", "text": "target_publisher restarted at trial 0", "at_trial": 0}
    log.event(0, first)
    log.rewarded(0, 0.5)
    log.event(5, {"event": "rewound", "text": "a b  c"})  # at the end: a run complete
    log.close()
    p = read_progress(path, HEADER, 5)
    assert p.events == [first, {"event": "rewound", "text": "a b  c"}] and p.next_trial == 1
    with open(path, "a") as f:
        f.write("e 1 {not json}\n")
    with pytest.raises(DataFileError, match=":6: damaged progress record"):
        read_progress(path, HEADER, 5)
