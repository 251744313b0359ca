"""rosbag2 tooling of the graph: the shared typestore (and, later, recording, replay, metrics)."""
