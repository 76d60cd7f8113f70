"""Recording I/O: rosbag2-compatible MCAP writing and reading (ROS-free)."""
