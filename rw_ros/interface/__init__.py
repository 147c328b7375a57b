"""The interface of rw_ros: node, topic, status and telemetry names, defined once."""
