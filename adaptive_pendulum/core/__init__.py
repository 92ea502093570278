"""Pure core: plant, trajectories, PD, learning laws, offline loop and metrics. No ROS import anywhere below."""
