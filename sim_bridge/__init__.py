"""MuJoCo emulation of CENTAURO: model building, ROS-free stepping (simulation) and the ROS node (bridge_node)."""
