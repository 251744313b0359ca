"""rosbag2 tooling of the graph: the shared typestore, recording, replay, the reader and the offline metrics."""
