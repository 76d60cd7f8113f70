"""replay: re-publish a recording's `target`/`target_joints` so a learner (with another rule, or
the same) trains on the identical target stream.

    replay FILE [--lockstep | --rate HZ] [--kind KIND] [--ros-args ...]

--lockstep (default) waits for each trial's reward like the target publisher (re-sending after
reward_timeout_s); --rate HZ publishes open loop at that rate. Runs as a node named `replay`
(parameters as the target publisher's, e.g. -p rewards_out:=FILE). Exits 0 when done.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence

import numpy as np

from . import OneLineParser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    p = OneLineParser(prog="replay", description=__doc__.split("\n\n")[0])
    p.add_argument("file", help="an ssrl_ros recording (.mcap)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="wait for each reward (default)")
    mode.add_argument("--rate", type=float, default=None, help="publish open loop at HZ")
    p.add_argument("--kind", default=None, help="the kind, when the recording does not say")
    args = p.parse_args(argv)

    from ..core.datasets import Dataset, get_kind, get_layout
    from ..errors import SsrlError
    from ..io.recording import TruncatedRecording, load_run
    from ..nodes.spin import run_node
    from ..nodes.target_publisher import TargetPublisher

    try:
        if args.rate is not None and not args.rate > 0:
            raise SsrlError(f"--rate must be > 0, got {args.rate}")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TruncatedRecording)
            run = load_run(args.file)
        for w in caught:
            print(f"replay: warning: {w.message}", file=sys.stderr)
        from ..report.recordings import happenings

        for line in happenings(run):
            print(f"replay: {line}", file=sys.stderr)
        kind = get_kind(args.kind or run.kind or "")
        if run.joints.shape[1] != kind.n_joints or np.isnan(run.joints).any():
            raise SsrlError(f"{args.file}: target_joints do not fit kind {kind.name} "
                            f"({run.joints.shape[1]} joints recorded)")
    except SsrlError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    data = Dataset(kind=kind, layout=get_layout(), joints=run.joints, position=run.position,
                   quaternion=run.quaternion, inputs=np.empty((run.trials, 0)),
                   targets=np.empty((run.trials, 0)), change=run.change)
    print(f"replay: {run.trials} trials of {kind.name} from {args.file} "
          f"({f'{args.rate:g} Hz open loop' if args.rate else 'lockstep'})", file=sys.stderr)
    return run_node(lambda: TargetPublisher("replay", data, open_loop_hz=args.rate or 0.0),
                    ["replay", *ros_args])


if __name__ == "__main__":
    raise SystemExit(main())
