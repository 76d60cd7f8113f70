"""ROS-free learning core: robot model, data sets, rules, network, batch engine, statistics."""
