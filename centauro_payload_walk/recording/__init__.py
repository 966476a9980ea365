"""Writing rosbag2 directories (metadata.yaml + one MCAP file) that ROS 2 Jazzy's tools read (ROS-free)."""
