"""The packed Inclination CDR is what rclpy serializes and deserializes, field for field."""

import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from vdi_analysis.inclination_cdr import serialize_inclination, VALUE_FIELDS
from vdi_msgs.msg import Inclination


def test_value_fields_are_the_message_fields_after_the_status_text():
    names = list(Inclination.get_fields_and_field_types())
    assert tuple(names[names.index('status_message') + 1:]) == VALUE_FIELDS


@pytest.mark.parametrize('frame_id,text', [('vdi_body', ''), ('b', 'gyro stale'),
                                           ('body_12', 'free fall: g_tilde 1.2 < 2'), ('', 'é')])
def test_rclpy_reads_it_back(frame_id, text):
    values = [0.1 * (i + 1) for i in range(len(VALUE_FIELDS))]
    values[VALUE_FIELDS.index('beta')] = math.nan
    data = serialize_inclination(12, 345, frame_id, Inclination.STATUS_DEGRADED, text, values)
    message = deserialize_message(data, Inclination)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (12, 345)
    assert (message.header.frame_id, message.status, message.status_message) == \
        (frame_id, Inclination.STATUS_DEGRADED, text)
    got = [getattr(message, name) for name in VALUE_FIELDS]
    assert [g for g in got if not math.isnan(g)] == [v for v in values if not math.isnan(v)]
    # The same size as rclpy's own (they differ only in the padding bytes' content).
    assert len(data) == len(serialize_message(message))
