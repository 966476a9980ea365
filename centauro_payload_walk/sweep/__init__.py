"""Campaigns (ROS-free): a grid or a seeded random sample of scenario and node parameters, each case run by the
headless runner on a local process pool or a Ray cluster, one results row per case. See cli/sweep.py."""
