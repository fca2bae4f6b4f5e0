"""
vdi_msgs/Inclination serialized as plain little-endian CDR, what rmw_fastrtps sends (no rclpy).

rosbags' generic serializer takes about 44 us per Inclination, rclpy's 37 us; reprocess writes
one per sample and must run at 100x real time at 100 Hz, so the one fixed layout is packed here
(about 2 us). test_inclination_cdr checks it against rclpy's serialization.
"""

import struct

from vdi_estimator.inclination import INCLINATION_FIELDS

CDR_LE = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_LENGTH = struct.Struct('<I')
# The float64 fields after status_message, in message order (those of the Estimate).
VALUE_FIELDS = tuple(name for name, _ in INCLINATION_FIELDS.pairs
                     if name not in ('status', 'message'))
_VALUES = struct.Struct(f'<{len(VALUE_FIELDS)}d')


def _string(buffer, text):
    """Append a CDR string (4-aligned length with its NUL, bytes, NUL)."""
    encoded = text.encode('utf-8') + b'\x00'
    buffer += b'\x00' * (-(len(buffer) - 4) % 4)
    buffer += _LENGTH.pack(len(encoded))
    buffer += encoded


def serialize_inclination(sec, nanosec, frame_id, status, status_message, values):
    """Return the CDR bytes of an Inclination; values: its VALUE_FIELDS in order."""
    buffer = bytearray(CDR_LE)
    buffer += _STAMP.pack(sec, nanosec)
    _string(buffer, frame_id)
    buffer.append(status)
    _string(buffer, status_message)
    buffer += b'\x00' * (-(len(buffer) - 4) % 8)
    buffer += _VALUES.pack(*values)
    return bytes(buffer)
