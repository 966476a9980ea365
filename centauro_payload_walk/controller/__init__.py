"""Hierarchical whole-body controller of paper Sec. III-C (ROS-free). Entry point:
`whole_body_controller.WholeBodyController`; `reference.ControllerReference` is what it tracks.

Nothing is imported here, so `reference` (used by the message converters) loads without pinocchio/proxsuite.
"""
