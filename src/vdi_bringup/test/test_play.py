"""play: a bag's messages come out as recorded, on time, or as fast as acknowledged, lossless."""

import contextlib
import re
import signal
import threading
import time

from conftest import tool
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from vdi_analysis.bag import BagWriter

RATE_HZ = 100.0
TOPICS = ('/vdi/imu/front', '/vdi/gyro')


def write_bag(path, seconds, start_ns=5 * 10**9):
    """Write seconds of 100 Hz Imu on TOPICS; message k has bag time and stamp start + k / rate."""
    with BagWriter(path) as bag:
        for topic in TOPICS:
            bag.add_topic(topic, 'sensor_msgs/msg/Imu')
        for k in range(round(seconds * RATE_HZ)):
            t = start_ns + round(k * 1e9 / RATE_HZ)
            for topic in TOPICS:
                imu = Imu()
                imu.header.stamp.sec, imu.header.stamp.nanosec = divmod(t, 10**9)
                imu.linear_acceleration.x = float(k)
                bag.write(topic, t, serialize_message(imu))


class Listener:
    """
    Subscribers in this process on the test's domain: (arrival time, message) per topic.

    `published` has each message's source timestamp (s, the publisher's clock at publish):
    the player's own timing, without this process's scheduling.
    """

    def __init__(self, domain, topics, depth=10000, answer=None, delay=0.0):
        """Subscribe; with answer, republish each header stamp there after delay s of work."""
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('play_listener', context=self.context)
        self.received = {topic: [] for topic in topics}
        self.published = {topic: [] for topic in topics}
        self._answer = None if answer is None else self.node.create_publisher(Imu, answer, 100)
        self._delay = delay
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        for topic in topics:
            message_type = Clock if topic == '/clock' else Imu
            self.node.create_subscription(
                message_type, topic,
                lambda message, info, topic=topic: self._on_message(topic, message, info), qos)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_message(self, topic, message, info):
        self.received[topic].append((time.monotonic(), message))
        self.published[topic].append(info['source_timestamp'] * 1e-9)
        if self._answer is not None:
            time.sleep(self._delay)
            self._answer.publish(Imu(header=message.header))

    def _spin(self):
        with contextlib.suppress(Exception):   # the context is shut down under it at the end
            while self.context.ok():
                self._executor.spin_once(timeout_sec=0.05)

    def wait_for(self, topic, count, timeout):
        deadline = time.monotonic() + timeout
        while len(self.received[topic]) < count and time.monotonic() < deadline:
            time.sleep(0.02)
        return len(self.received[topic]) >= count

    def close(self):
        self.context.try_shutdown()
        self._thread.join(5)


@pytest.fixture
def listener(ros_env):
    listeners = []

    def make(topics, depth=10000):
        listeners.append(Listener(int(ros_env['ROS_DOMAIN_ID']), topics, depth))
        return listeners[-1]
    yield make
    for made in listeners:
        made.close()


def indices(received):
    return [int(message.linear_acceleration.x) for _, message in received]


def play_time(output):
    """Return the seconds play says it played for."""
    return float(re.search(r'messages on \d+ topics in ([0-9.]+) s', output)[1])


def test_rate_one_keeps_the_recorded_timing(processes, listener, tmp_path):
    write_bag(tmp_path / 'bag', 1.0)
    heard = listener(TOPICS)
    player = processes([tool('play'), str(tmp_path / 'bag')], 'play')
    assert player.wait(timeout=60) == 0, player.output
    assert heard.wait_for(TOPICS[0], 100, 5.0), player.output
    published = heard.published[TOPICS[0]]
    assert indices(heard.received[TOPICS[0]]) == list(range(100))
    # Message k is due k / rate after the first: a timer that ignored the recording (all at
    # once, or one period per message of both topics) is off by 0.5 s or more. Judged by when
    # play published (the source timestamps), not by when this busy process got to it.
    lateness = [sent - published[0] - k / RATE_HZ for k, sent in enumerate(published)]
    assert max(abs(x) for x in lateness) < 0.05, lateness
    assert '/vdi/imu/front: 100' in player.output and '/vdi/gyro: 100' in player.output


def test_rate_zero_is_lossless_and_faster_than_real_time(processes, listener, tmp_path):
    seconds = 10.0
    write_bag(tmp_path / 'bag', seconds)
    # A reliable listener whose queue holds the bag: what the burst loses in transit is
    # repaired before the player exits (see play.py).
    heard = listener(TOPICS, depth=1000)
    player = processes([tool('play'), str(tmp_path / 'bag'), '--rate', '0'], 'play')
    assert player.wait(timeout=60) == 0, player.output
    for topic in TOPICS:
        assert heard.wait_for(topic, 1000, 5.0), (topic, len(heard.received[topic]))
        assert indices(heard.received[topic]) == list(range(1000)), topic
    elapsed = play_time(player.output)
    print(f'\nplay --rate 0 into a reliable subscriber: {seconds:g} s of {RATE_HZ:g} Hz data on '
          f'{len(TOPICS)} topics in {elapsed:.3f} s, {seconds / elapsed:.0f}x real time')
    assert seconds / elapsed >= 10.0


def test_pace_by_an_answer_topic_keeps_a_slow_small_queue_lossless(
        processes, ros_env, tmp_path):
    write_bag(tmp_path / 'bag', 10.0)
    # A consumer with a queue of 20 that takes 1 ms per message and answers each on
    # /vdi/answer with its stamp: 2000 messages back to back would overflow it a hundred times
    # over; paced 0.1 s (10 samples, 20 messages) ahead of the answers nothing overflows.
    slow = Listener(int(ros_env['ROS_DOMAIN_ID']), TOPICS, depth=20, answer='/vdi/answer',
                    delay=0.001)
    try:
        player = processes([tool('play'), str(tmp_path / 'bag'), '--rate', '0', '--pace-by',
                            'answer', '--pace-window', '0.1'], 'play')
        assert player.wait(timeout=60) == 0, player.output
        for topic in TOPICS:
            assert slow.wait_for(topic, 1000, 5.0), (topic, len(slow.received[topic]))
            assert indices(slow.received[topic]) == list(range(1000)), topic
        assert 'going on' not in player.output
    finally:
        slow.close()


def test_topics_and_clock(processes, listener, tmp_path):
    write_bag(tmp_path / 'bag', 0.5)
    heard = listener([*TOPICS, '/clock'])
    # Relative names are in /vdi.
    player = processes([tool('play'), str(tmp_path / 'bag'), '--rate', '0', '--clock',
                        '--topics', 'gyro'], 'play')
    assert player.wait(timeout=60) == 0, player.output
    assert heard.wait_for('/vdi/gyro', 50, 5.0)
    time.sleep(0.3)
    assert indices(heard.received['/vdi/gyro']) == list(range(50))
    assert heard.received['/vdi/imu/front'] == []
    # One /clock per recorded time, with that time, before the message of that time.
    clock = [(t, m.clock.sec * 10**9 + m.clock.nanosec) for t, m in heard.received['/clock']]
    assert [ns for _, ns in clock] == [5 * 10**9 + k * 10**7 for k in range(50)]


def test_loop_repeats_until_ctrl_c_which_exits_zero_with_counts(processes, listener, tmp_path):
    write_bag(tmp_path / 'bag', 0.2)
    heard = listener(TOPICS)
    player = processes([tool('play'), str(tmp_path / 'bag'), '--loop'], 'play')
    assert heard.wait_for(TOPICS[0], 50, 30.0), player.output
    started = time.monotonic()
    assert player.signal(signal.SIGINT, timeout=10) == 0, player.output
    assert time.monotonic() - started < 2.0
    received = indices(heard.received[TOPICS[0]])
    assert received == (list(range(20)) * len(received))[:len(received)]
    count = int(re.search(r'/vdi/imu/front: (\d+)', player.output)[1])
    assert count >= len(received) and 'Traceback' not in player.output


def test_bad_bag_and_unknown_topic_exit_2(processes, tmp_path):
    missing = processes([tool('play'), str(tmp_path / 'nothing')], 'missing')
    assert missing.wait(timeout=30) == 2
    assert 'cannot read the bag' in missing.output
    write_bag(tmp_path / 'bag', 0.1)
    unknown = processes([tool('play'), str(tmp_path / 'bag'), '--topics', 'truth'], 'unknown')
    assert unknown.wait(timeout=30) == 2
    assert 'no topic /vdi/truth in the bag; it has /vdi/gyro, /vdi/imu/front' in unknown.output
