"""NSP, the NRWA-T6 wheel protocol (PROTOCOL.md): framing, CRC, fixed point, messages, the
device that answers a flight driver, and the link (a pseudo-terminal or a serial port).

Pure Python over the wheel's parameter table: no ROS here; wheel_node plugs a `Device` into
its command path through `rw_ros.nodes.nsp_port`.
"""
