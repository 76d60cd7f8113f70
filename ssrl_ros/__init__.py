"""ssrl_ros: stochastic-synapse reinforcement learning (Shah & Hougen, IJCNN 2020) on ROS 2.

The learning core (`ssrl_ros.core`) is ROS-free; the ROS 2 nodes are thin adapters over it.
"""

__version__ = "0.1.0"
