"""record: a bag of every message published while it ran, read back with rosbags."""

import signal
import time

from conftest import helper_command, tool
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml


def recorded(path, topic):
    """Return (type, [theta...]) of topic in the bag, read with rosbags alone."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        (connection,) = [c for c in reader.connections if c.topic == topic]
        typestore.register({name: kind for name, kind in get_types_from_msg(
            connection.msgdef.data, connection.msgtype).items() if name not in typestore.types})
        thetas = [typestore.deserialize_cdr(data, c.msgtype).theta
                  for c, _, data in reader.messages(connections=[connection])]
    return connection.msgtype, thetas


def record_burst(processes, tmp_path, count, rate, signal_number=signal.SIGINT):
    """Record a talker's burst of count messages at rate Hz; return (bag path, recorder)."""
    bag = tmp_path / 'bag'
    talker = processes(helper_command('talker.py') + [
        '--count', str(count), '--rate', str(rate)], 'talker')
    # Relative: the recorder's namespace is /vdi, the talker publishes /vdi/inclination.
    recorder = processes([tool('record'), '-o', str(bag), 'inclination'], 'record')
    recorder.wait_for_output('subscribed to /vdi/inclination', timeout=60)
    started = time.monotonic()
    talker.wait_for_output(f'published {count}', timeout=120)
    elapsed = time.monotonic() - started
    assert recorder.signal(signal_number, timeout=30) == 0, recorder.output
    return bag, recorder, elapsed


def test_recorded_bag_holds_every_message(processes, tmp_path):
    bag, recorder, _ = record_burst(processes, tmp_path, count=1000, rate=500)
    assert '/vdi/inclination: 1000 [vdi_msgs/msg/Inclination]' in recorder.output
    msgtype, thetas = recorded(bag, '/vdi/inclination')
    assert msgtype == 'vdi_msgs/msg/Inclination'
    # Every message once, in order.
    assert thetas == [i / 1000.0 for i in range(1000)]
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    (topic,) = metadata['topics_with_message_count']
    assert topic['message_count'] == 1000
    # The talker's QoS, for playback (the graph does not carry the depth).
    (qos,) = topic['topic_metadata']['offered_qos_profiles']
    assert (qos['reliability'], qos['durability']) == ('reliable', 'volatile')


def test_sigterm_closes_the_bag_and_all_finds_late_topics(processes, tmp_path):
    bag = tmp_path / 'bag'
    recorder = processes([tool('record'), '--all', '-o', str(bag)], 'record')
    recorder.wait_for_output('recording all topics', timeout=60)
    # The topic appears after the recorder started.
    talker = processes(helper_command('talker.py') + ['--count', '200', '--rate', '200'],
                       'talker')
    talker.wait_for_output('published 200', timeout=120)
    assert recorder.signal(signal.SIGTERM, timeout=30) == 0, recorder.output
    assert '/vdi/inclination: 200' in recorder.output
    assert recorded(bag, '/vdi/inclination')[1] == [i / 1000.0 for i in range(200)]


def test_duration_ends_the_recording(processes, tmp_path):
    bag = tmp_path / 'bag'
    recorder = processes([tool('record'), '-a', '-o', str(bag), '--duration', '1'], 'record')
    assert recorder.wait(timeout=60) == 0, recorder.output
    assert (bag / 'metadata.yaml').is_file()
    with Reader(bag) as reader:
        assert reader.message_count == sum(c.msgcount for c in reader.connections)


def test_refuses_an_existing_bag_and_needs_topics(processes, tmp_path):
    existing = processes([tool('record'), '-o', str(tmp_path), 'inclination'], 'existing')
    assert existing.wait(timeout=30) == 2
    assert 'exists already' in existing.output
    nothing = processes([tool('record'), '-o', str(tmp_path / 'new')], 'nothing')
    assert nothing.wait(timeout=30) == 2
    assert 'give the topics to record, or --all' in nothing.output


def test_benchmark_burst_throughput(processes, tmp_path):
    count = 5000
    bag, recorder, elapsed = record_burst(processes, tmp_path, count=count, rate=2000)
    thetas = recorded(bag, '/vdi/inclination')[1]
    with Reader(bag) as reader:
        received = [stamp for _, stamp, _ in reader.messages()]
    span = (received[-1] - received[0]) * 1e-9
    print(f'\nrecord benchmark: {count} Inclination messages, talker asked for 2 kHz: '
          f'received at {(count - 1) / span:.0f} msg/s, {count / elapsed:.0f} msg/s end to end '
          f'(with the match wait); recorded {len(thetas)}')
    assert thetas == [i / 1000.0 for i in range(count)]


def test_typed_topic_is_subscribed_before_any_publisher(processes, tmp_path):
    bag = tmp_path / 'bag'
    recorder = processes([tool('record'), '-o', str(bag), '--type',
                          'inclination=vdi_msgs/msg/Inclination'], 'record')
    # No publisher exists yet: the subscription is made from the given type alone.
    recorder.wait_for_output('subscribed to /vdi/inclination [vdi_msgs/msg/Inclination]',
                             timeout=60)
    talker = processes(helper_command('talker.py') + ['--count', '300', '--rate', '300'],
                       'talker')
    talker.wait_for_output('published 300', timeout=120)
    assert recorder.signal(signal.SIGINT, timeout=30) == 0, recorder.output
    assert recorded(bag, '/vdi/inclination')[1] == [i / 1000.0 for i in range(300)]
