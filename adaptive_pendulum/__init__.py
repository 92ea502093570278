"""adaptive_pendulum: Nordgren & Meckl (1993), a neural-network vs. a model-based adaptive controller, as a ROS 2
lab."""

__version__ = "0.1.0"
