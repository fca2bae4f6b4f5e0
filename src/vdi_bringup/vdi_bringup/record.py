"""
Record topics into a rosbag2 bag: MCAP storage, metadata version 9 (what Jazzy's `ros2 bag` reads).

usage: record [-o DIR] (TOPIC ... | --all) [--type TOPIC=TYPE ...] [--duration S] [--queue N]
              [--ros-args ...]

Relative topic names are in the tool's namespace, /vdi (``inclination`` is /vdi/inclination;
``--ros-args -r __ns:=/robot1`` moves it). A topic is recorded from the moment it has a publisher:
the graph is checked every 0.5 s, so with --all topics that appear later are picked up too. The
messages are stored as the CDR bytes that arrive (a raw subscription, nothing deserialized),
stamped with the time of reception; custom types (vdi_msgs) are stored with their full definition.
Lossless on this host: the subscription is reliable when all publishers are, with a queue of
--queue messages to ride out stalls. A topic given with --type is subscribed at once (reliable),
before any publisher exists: for a publisher that starts at full speed, such as a lockstep sim,
whose first messages would otherwise go by before the graph check sees the topic. Ctrl-C, SIGTERM
or --duration ends the recording, closes the bag and prints the message count per topic.
"""

import argparse
from functools import partial
from pathlib import Path
import sys
import time

from rclpy.qos import ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from vdi_analysis.bag import BagWriter, STORAGE, UnknownTypeError
from vdi_bringup.message_text import message_class
from vdi_bringup.topics import offered_qos, run_tool, subscription_qos, ToolNode

DISCOVERY_PERIOD = 0.5
DEFAULT_QUEUE = 5000
# At the stop, messages already received are still written, for at most this long (s).
DRAIN_TIMEOUT = 2.0
DRAIN_IDLE = 0.05


class Recorder(ToolNode):
    """Subscribe to the wanted topics as they appear and write every message to the bag."""

    def __init__(self, context, options):
        """Create the bag and start looking for topics."""
        super().__init__('vdi_record', context)
        self._wanted = None if options.all else [self.resolve_topic_name(t)
                                                 for t in options.topics]
        self._queue = options.queue
        self._bag = BagWriter(options.output)
        self._recorded = {}
        self._skipped = set()
        self._clock = self.get_clock()
        self._started = time.monotonic()
        what = 'all topics' if self._wanted is None else ', '.join(self._wanted)
        print(f'record: recording {what} to {options.output} ({STORAGE})', flush=True)
        for topic, msgtype in options.types:
            self._subscribe(self.resolve_topic_name(topic), msgtype, [])
        self._timers_of_run = [self.create_timer(DISCOVERY_PERIOD, self._discover)]
        if options.duration is not None:
            self._timers_of_run.append(self.create_timer(options.duration, self.finish))
        self._discover()

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._skipped or \
                    (self._wanted is not None and topic not in self._wanted):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            if len(types) != 1:
                self._skip(topic, f'it has several types ({", ".join(types)})')
                continue
            self._subscribe(topic, types[0], publishers)

    def _subscribe(self, topic, msgtype, publishers):
        try:
            subscription_type = message_class(msgtype)
            self._bag.add_topic(topic, msgtype, offered_qos(publishers))
        except (ValueError, UnknownTypeError) as error:
            self._skip(topic, str(error))
            return
        qos = subscription_qos(publishers, self._queue)
        if not publishers:
            qos.reliability = ReliabilityPolicy.RELIABLE
        self._recorded[topic] = self.create_subscription(
            subscription_type, topic, partial(self._write, topic), qos, raw=True)
        print(f'record: subscribed to {topic} [{msgtype}]', flush=True)

    def _skip(self, topic, reason):
        self._skipped.add(topic)
        print(f'record: not recording {topic}: {reason}', file=sys.stderr, flush=True)

    def _write(self, topic, data):
        self._bag.write(topic, self._clock.now().nanoseconds, data)

    def matched(self):
        """Return True when the subscription of every recorded topic has met a publisher."""
        return bool(self._recorded) and all(
            subscription.get_publisher_count() > 0 for subscription in self._recorded.values())

    def drain(self, executor):
        """Write what is still queued, until nothing arrives for DRAIN_IDLE s."""
        # Only subscriptions may run now: a callback that writes nothing means the queue is empty.
        for timer in self._timers_of_run:
            timer.cancel()
        deadline = time.monotonic() + DRAIN_TIMEOUT
        while time.monotonic() < deadline:
            written = sum(self._bag.counts.values())
            executor.spin_once(timeout_sec=DRAIN_IDLE)
            if sum(self._bag.counts.values()) == written:
                return

    def close(self):
        """Close the bag and print what it holds."""
        self._bag.close()
        counts = self._bag.counts
        print(f'record: {sum(counts.values())} messages on {len(counts)} topics in '
              f'{time.monotonic() - self._started:.1f} s, bag {self._bag.path}', flush=True)
        for topic, count in counts.items():
            print(f'  {topic}: {count} [{self._bag.types[topic]}]', flush=True)
        for topic in self._wanted or ():
            if topic not in counts:
                print(f'  {topic}: never published', flush=True)


def topic_type(text):
    """Return (topic, type) of 'TOPIC=TYPE'."""
    topic, separator, msgtype = text.partition('=')
    if not topic or not separator or msgtype.count('/') != 2:
        raise argparse.ArgumentTypeError(f"'{text}' is not TOPIC=package/msg/Type")
    return topic, msgtype


def parse_arguments(argv):
    """Return the options of the command line (ROS arguments removed)."""
    parser = argparse.ArgumentParser(
        prog='record', description='Record topics into a rosbag2 bag (MCAP, metadata v9). '
        'Relative names are in /vdi. Stop with Ctrl-C (or --duration): the bag is closed and '
        'the message count per topic printed.')
    parser.add_argument('topics', nargs='*', metavar='TOPIC', help='topics to record')
    parser.add_argument('-a', '--all', action='store_true',
                        help='record every topic, also those that appear later')
    parser.add_argument('--type', dest='types', action='append', default=[],
                        type=topic_type, metavar='TOPIC=TYPE',
                        help='subscribe to TOPIC (e.g. truth=vdi_msgs/msg/PendulumState) at '
                        'once, reliable, before a publisher appears (repeatable)')
    parser.add_argument('-o', '--output', type=Path,
                        help='bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS)')
    parser.add_argument('-d', '--duration', type=float, metavar='S',
                        help='stop after S seconds (default: until Ctrl-C or SIGTERM)')
    parser.add_argument('--queue', type=int, default=DEFAULT_QUEUE, metavar='N',
                        help='subscription queue depth per topic (default %(default)s)')
    options = parser.parse_args(argv)
    if bool(options.topics or options.types) == options.all:
        parser.error('give the topics to record, or --all')
    if options.duration is not None and not options.duration > 0:
        parser.error('--duration must be > 0')
    if options.queue < 1:
        parser.error('--queue must be >= 1')
    if options.output is None:
        options.output = Path(time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    if options.output.exists():
        parser.error(f'{options.output} exists already: give a new bag directory')
    return options


def main(argv=None):
    """Run the recorder; return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    options = parse_arguments(remove_ros_args(argv))
    return run_tool(lambda context: Recorder(context, options), argv)
