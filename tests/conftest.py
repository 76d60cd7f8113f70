import os
import signal

# Tests send Ctrl-C to the processes they start, as a terminal would; a suite started with SIGINT
# ignored (e.g. as a script's background job) would pass that on to them, and none would stop.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# Every process the suite starts stays on loopback DDS (docs/spec.md §4), even before the ROS
# tests.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

# A DDS domain of the suite's own (set here in pytest's main process, so that pytest-xdist's
# workers inherit it), and under pytest-xdist (make test runs TEST_WORKERS of them) one per
# worker next to it: the nodes of two tests on one domain would read each other's topics. Kept
# in 100-232 (232: the highest whose Fast DDS ports fit; 0, the default, is a developer's own
# graph).
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw"):
    _base = int(os.environ["ROS_DOMAIN_ID"])
    os.environ["ROS_DOMAIN_ID"] = str(100 + (_base - 100 + int(_worker[2:])) % 133)
