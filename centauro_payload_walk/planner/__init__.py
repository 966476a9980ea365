"""The CoM motion planner (paper Sec. III-A): crawl gait, footholds, swing trajectories and the MPC (ROS-free).

Entry point: planner.com_planner.ComPlanner. This package file imports nothing, so message converters can use the
light data types (velocity_command, reference) without loading pinocchio and proxsuite.
"""
