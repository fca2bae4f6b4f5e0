"""
Conversions between the pure modules' dataclasses and ROS messages, by field name (no rclpy).

A pure dataclass (an estimate, a plant truth, a controller output) carries the fields of its
message under the same names, except for the renames a `FieldMap` lists. Its conversions copy
every dataclass field, so a field added to both is converted without touching this code.
"""

from dataclasses import fields


class FieldMap:
    """The field correspondence of one dataclass and one message type."""

    def __init__(self, dataclass_type, renames=None, skip=()):
        """Map the fields; renames: {dataclass field: message field}; skip: not in the message."""
        renames = renames or {}
        self.dataclass_type = dataclass_type
        self.pairs = tuple((f.name, renames.get(f.name, f.name))
                           for f in fields(dataclass_type) if f.name not in skip)

    def to_message(self, value, msg):
        """Copy the fields of the dataclass value into msg (in place); return msg."""
        for source, target in self.pairs:
            setattr(msg, target, getattr(value, source))
        return msg

    def from_message(self, msg, **extra):
        """Return the dataclass built from msg's fields (extra: the skipped ones)."""
        return self.dataclass_type(
            **{source: getattr(msg, target) for source, target in self.pairs}, **extra)
