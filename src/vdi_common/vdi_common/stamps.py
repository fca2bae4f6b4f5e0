"""builtin_interfaces/Time stamps as integer nanoseconds and float seconds (no rclpy)."""

NANOSECONDS = 1_000_000_000


def to_nanoseconds(stamp):
    """Return a stamp (anything with sec and nanosec) as integer nanoseconds."""
    return stamp.sec * NANOSECONDS + stamp.nanosec


def to_seconds(stamp):
    """Return a stamp as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def set_nanoseconds(stamp, nanoseconds):
    """Set a stamp (in place) to integer nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(nanoseconds, NANOSECONDS)
