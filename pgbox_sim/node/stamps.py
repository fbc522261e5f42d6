"""ROS time stamps <-> seconds, for header stamps of rclpy and of rosbags messages alike."""


def seconds(header):
    """[s] of a message header's stamp (anything with ``.stamp.sec`` and ``.stamp.nanosec``)."""
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def split(t):
    """``(sec, nanosec)`` of `t` [s], rounded to the nearest nanosecond (nanosec < 1e9)."""
    return divmod(int(round(t * 1e9)), 1_000_000_000)


def set_stamp(header, t):
    """Set ``header.stamp`` to `t` [s]."""
    header.stamp.sec, header.stamp.nanosec = split(t)
