"""Thin ROS 2 shells: message conversion, parameters, diagnostics and the node executables."""
