"""Payload-adaptive crawl locomotion for CENTAURO (Zhao et al., ICRA 2021), ROS 2 Jazzy + MuJoCo.

Everything directly in this package (and its sub-packages except `ros`) is ROS-free core.
"""
