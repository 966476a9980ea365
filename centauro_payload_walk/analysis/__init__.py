"""Offline analysis of recorded runs: reading bags, the judging metrics, the paper's plots, reports (ROS-free)."""
