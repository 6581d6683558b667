"""Pose of a robot's core from an overhead camera (ArUco markers)."""
