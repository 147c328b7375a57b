"""Files: CSV, bags (rosbags) and `rw-ros record`."""
