"""The graph's wire format, with no ROS import: topic names and types, QoS, CDR codecs of every topic.

Used by the nodes (raw publishing and reading on the hot path) and by bag/ (writing offline runs, reading bags).
"""
