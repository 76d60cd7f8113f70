import os

# Every process the suite starts stays on loopback DDS (docs/spec.md §4), even before the ROS
# tests.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

# Under pytest-xdist (make test runs two workers) each worker has a DDS domain of its own: the
# nodes of two tests on one domain would read each other's topics. Domains stay <= 232 (the
# highest whose Fast DDS ports fit), next to the one the suite was given.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw") and "ROS_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str((int(os.environ["ROS_DOMAIN_ID"]) + int(_worker[2:]))
                                      % 233)
