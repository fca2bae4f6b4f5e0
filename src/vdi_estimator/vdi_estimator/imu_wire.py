"""
sensor_msgs/Imu as the estimator reads it: from serialized CDR in place, or from a message.

Taking the Python message costs about 18 us, three times a sample; plain little-endian CDR, what
rmw_fastrtps sends, is read in place instead (`read_imu`). Both give the message's 37 float64
fields in message order, so the node and the offline tools read a reading the same way.
No rclpy here: the node deserializes other encodings itself and calls `imu_values`.
"""

import struct

# A serialized sensor_msgs/Imu ends in 37 float64: orientation (4), its covariance (9),
# angular_velocity (3), its covariance (9), linear_acceleration (3), its covariance (9).
ANGULAR_VELOCITY, ANGULAR_VELOCITY_COVARIANCE = 13, 16
LINEAR_ACCELERATION, LINEAR_ACCELERATION_COVARIANCE = 25, 28
CDR_LE = b'\x00\x01'
_CDR_HEADER = struct.Struct('<iII')   # stamp sec, nanosec, frame_id length with its NUL
_CDR_VALUES = struct.Struct('<37d')


class NotLittleEndianCdr(ValueError):
    """Serialized data in another encoding than plain little-endian CDR."""


def read_imu(data):
    """
    Return (sec, nanosec, frame_id, values) of a serialized sensor_msgs/Imu in plain CDR LE.

    values are its 37 float64 fields in message order (see ANGULAR_VELOCITY etc.). Raise
    NotLittleEndianCdr for another encoding, ValueError if data is not an Imu.
    """
    if data[:2] != CDR_LE:
        raise NotLittleEndianCdr(f'encapsulation {bytes(data[:2]).hex()} is not CDR LE')
    try:
        sec, nanosec, length = _CDR_HEADER.unpack_from(data, 4)
        frame_id = data[16:15 + length].decode('utf-8', 'replace')
        # Offsets count from the end of the 4-byte encapsulation; float64 are 8-aligned.
        values = _CDR_VALUES.unpack_from(data, 4 + ((12 + length + 7) & ~7))
    except struct.error as error:
        raise ValueError(f'malformed Imu ({len(data)} bytes): {error}') from None
    return sec, nanosec, frame_id, values


def imu_values(msg):
    """Return (sec, nanosec, frame_id, values) of an Imu message, values as read_imu gives."""
    values = (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w,
              *msg.orientation_covariance,
              msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z,
              *msg.angular_velocity_covariance,
              msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z,
              *msg.linear_acceleration_covariance)
    stamp = msg.header.stamp
    return stamp.sec, stamp.nanosec, msg.header.frame_id, tuple(float(v) for v in values)


def unknown_covariance(diagonal):
    """Return whether a covariance diagonal means 'unknown' (REP-145: [0] = -1, or all zero)."""
    return diagonal[0] == -1.0 or tuple(diagonal) == (0.0, 0.0, 0.0)
