"""ROS 2 adapters over the core: one Node subclass per file, each module's `main()` is an
executable (`ros2 run ssrl_ros <name>`)."""
