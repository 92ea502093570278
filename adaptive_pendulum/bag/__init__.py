"""MCAP bags in rosbag2's (Jazzy) format: writing (the recorder, offline runs), reading, analysis, figures.

Nothing here imports ROS: message definitions and type hashes come from the installed .msg/.json files, CDR from
wire/ (numpy for the graph's fixed layouts, mcap_ros2 for the rest).
"""

from ..core.errors import BadInput


class BagError(BadInput):
    """A bag that cannot be used; the message is one line naming the problem (the CLI exits 2)."""
