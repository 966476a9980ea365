"""Command-line tools for pip users (no ros2cli): `payload_walk <subcommand>`."""
