"""Thin rclpy nodes around the core: one Node subclass per file (Fig. 1 / Fig. 2 as a graph)."""
