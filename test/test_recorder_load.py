"""The recorder loses nothing at 1 kHz: every sample between the first and last is in the bag."""

import numpy as np
from rosbags.highlevel import AnyReader
from suite import start_suite
from vdi_common.testing import executable_path

RATE_HZ = 1000.0
TOPICS = ['/vdi/imu/front', '/vdi/imu/rear', '/vdi/gyro', '/vdi/truth']


def test_recorder_under_1khz_load_loses_nothing(processes, tmp_path):
    start_suite(processes, {'sim': {'rate_hz': RATE_HZ, 'real_time_factor': 1.0,
                                    'lockstep': False}}, roles=('sim',))
    bag = tmp_path / 'load_bag'
    recorder = processes([str(executable_path('vdi_bringup', 'record')), '-o', str(bag),
                          *TOPICS, '--duration', '8'], 'record')
    assert recorder.popen.wait(60) == 0, recorder.output

    stamps = {topic: [] for topic in TOPICS}
    with AnyReader([bag]) as reader:
        assert {c.topic for c in reader.connections} == set(TOPICS)
        for connection, _, raw in reader.messages():
            header = reader.deserialize(raw, connection.msgtype).header
            stamps[connection.topic].append(header.stamp.sec * 10**9 + header.stamp.nanosec)
    period_ns = 10**9 / RATE_HZ
    for topic, values in stamps.items():
        values = np.sort(np.array(values, dtype=np.int64))
        assert len(values) > 0.5 * 8 * RATE_HZ, (topic, len(values), recorder.output)
        steps = np.diff(values) / period_ns
        # Sample k is stamped start + k / rate: a lost message is a step of two periods.
        assert np.allclose(steps, 1.0, atol=1e-3), (topic, np.unique(np.round(steps)))
    # Within the time all four were recorded (each is subscribed once the recorder sees it),
    # every sample set is complete: the topics carry the same stamps.
    start = max(min(v) for v in stamps.values())
    end = min(max(v) for v in stamps.values())
    windows = [{x for x in v if start <= x <= end} for v in stamps.values()]
    assert len(windows[0]) > 0.5 * 8 * RATE_HZ
    assert all(window == windows[0] for window in windows)
