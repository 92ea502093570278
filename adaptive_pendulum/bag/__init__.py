"""MCAP bags in rosbag2's (Jazzy) format: writing (recorder, offline runs), reading, analysis, figures.

Everything here but the two nodes works without ROS: the message definitions and type hashes come from the
installed .msg/.json files, CDR is encoded and decoded with numpy (our fixed layouts) or mcap_ros2.
"""


class BagError(ValueError):
    """A bag that cannot be used; the message is one line naming the problem (the CLI exits 2)."""
