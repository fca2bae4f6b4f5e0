"""
Replay a rosbag2 bag (MCAP, as `record` writes it): the stand-in for `ros2 bag play`.

usage: play BAG [--rate F] [--loop] [--clock] [--topics T ...] [--pace-by TOPIC]
            [--pace-window S] [--queue N] [--wait S] [--ros-args ...]

The messages are published as the CDR bytes stored in the bag (nothing is deserialized), in the
bag's time order, on the recorded topics (relative --topics names are in /vdi). Publishers are
reliable with a queue of --queue messages, transient local where every recorded publisher was.
Before the first message the player waits until every played topic has a subscriber (at most
--wait s; then it plays anyway and names the topics nobody listens to), plus MATCH_SETTLE s for
the subscribers' side of the match.

Timing: message i goes out at start + (t_i - t_0) / rate on the steady clock, t_i its recorded
(reception) time. With --rate 0 they go out back to back, and at the end the player waits (at
most FLUSH_TIMEOUT s) until the reliable subscribers have acknowledged the last ones. Such a
burst can lose samples between two processes before they reach the reader's queue (1207
messages in 0.07 s into a busy estimator lost a fifth: best-effort samples are gone, a reliable
one is repaired only at the writer's next heartbeat, Fast DDS: 3 s), and nothing in DDS tells a
publisher that a subscriber has *taken* a message: an acknowledgement only says that the sample
is in the reader's queue (a reliable depth-100 reader acknowledged, then lost, 770 of 1000
messages when the writer was paced by acknowledgements; pacing by them gave 70 messages/s).
For a lossless replay, --pace-by TOPIC closes the loop where DDS cannot: TOPIC is the
consumer's answer (the estimator's inclination, stamped with the sample it answers), and
a message whose header stamp is more than --pace-window s ahead of the newest answer waits for
it; so play goes at the consumer's speed and at most that window is in flight. Messages without
a header are not held; after PACE_STALL s without an answer (a consumer that dropped a sample)
the player goes on. --clock publishes
rosgraph_msgs/Clock with the recorded time of the messages, before the first message of each new
time (for nodes with use_sim_time); a bag with its own /clock topic replays it as any other
topic instead. --loop starts again at the
end, with the recorded times continued. Ctrl-C or SIGTERM stops after the current message; the
count per topic is printed and the exit code is 0. A bag that cannot be read, or a --topics name
it does not have, is an error: exit code 2.
"""

import argparse
from pathlib import Path
import struct
import sys
import time

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import Reader, ReaderError
from rosgraph_msgs.msg import Clock
from vdi_bringup.message_text import message_class
from vdi_bringup.topics import run_tool, ToolNode

DEFAULT_QUEUE = 1000
DEFAULT_WAIT = 10.0       # s for every played topic to get a subscriber
MATCH_SETTLE = 0.5        # s after the publishers see their subscribers, for the other side
FLUSH_TIMEOUT = 5.0       # s at the end for the last acknowledgements (> one heartbeat, 3 s)
CDR_LE = b'\x00\x01'
HEADER_STAMP = struct.Struct('<iI')
STEP_PERIOD = 0.05        # s of publishing per callback: the stop flag is checked in between
CLOCK_TOPIC = '/clock'
DEFAULT_PACE_WINDOW = 0.5  # s of header stamps ahead of the answers (--pace-by)
PACE_QUEUE = 100
PACE_CHECK = 0.1          # s between two looks for stalled answers
PACE_STALL = 1.0          # s without an answer: go on (the consumer dropped something)


class Player(ToolNode):
    """Publish a bag's messages with their recorded timing (see the module docstring)."""

    def __init__(self, context, options, reader):
        """Create a publisher per played topic; playing starts once they have subscribers."""
        super().__init__('vdi_play', context)
        self._options = options
        self._reader = reader
        self._connections = [c for c in reader.connections if c.topic in options.topics]
        self._topic_publishers = {}
        for connection in self._connections:
            if connection.topic not in self._topic_publishers:
                self._topic_publishers[connection.topic] = self.create_publisher(
                    message_class(connection.msgtype), connection.topic,
                    replay_qos(connection, options.queue))
        self._clock_publisher = (self.create_publisher(Clock, CLOCK_TOPIC, options.queue)
                                 if options.clock else None)
        self._clock_message = Clock()
        self.counts = dict.fromkeys(self._topic_publishers, 0)
        self._messages = None
        self._next = None
        self._origin = None       # (steady time, recorded time) that t maps from
        self._offset = 0          # ns added to the recorded times (--loop)
        self._last_time = None    # recorded time (with offset) of the last message published
        self._clock_time = None
        self._first_time = None   # recorded time of the first message played
        self._published_at = None
        self._started = None
        self._waiting_since = time.monotonic()
        self._matched_at = None
        self._step = self.create_guard_condition(self._on_step)
        # --pace-by: played topics whose messages start with a header, the answers' newest stamp.
        self._stamped = {c.topic: has_header(c.msgtype) for c in self._connections}
        self._answers = None
        self._answered = None     # newest header stamp (ns) on the pacing topic
        self._pace_floor = None   # stamp (ns) the window counts from before any answer
        self._blocked = False
        self._progress_at = None  # steady time of the last answer (or of the start)
        if options.pace_by:
            self.create_timer(PACE_CHECK, self._check_stall)
        print(f'play: {options.bag}: {", ".join(self._topic_publishers)}; rate '
              + ('0 (back to back)' if options.rate == 0
                 else f'{options.rate:g}') + (', looping' if options.loop else ''), flush=True)
        self._step.trigger()

    def _on_step(self):
        if self._started is None:
            self._wait_for_subscribers()
        else:
            self._publish_due()
        if self.exit_code is None and not self._blocked:
            self._step.trigger()

    def _subscribe_to_answers(self):
        """Subscribe to the --pace-by topic once it is in the graph; return True when done."""
        if self._answers is None:
            topic = self._options.pace_by
            types = self.topic_types(topic)
            if len(types) != 1:
                return False
            self._answers = self.create_subscription(
                message_class(types[0]), topic, self._on_answer,
                QoSProfile(depth=PACE_QUEUE, reliability=ReliabilityPolicy.BEST_EFFORT),
                raw=True)
        return self._answers.get_publisher_count() > 0

    def _on_answer(self, data):
        stamp = header_stamp(data)
        if stamp is not None and (self._answered is None or stamp > self._answered):
            self._answered = stamp
            self._progress_at = time.monotonic()
            if self._blocked:
                self._blocked = False
                self._step.trigger()

    def _check_stall(self):
        """Go on when the answers stopped for PACE_STALL s (a consumer that drops samples)."""
        if self._blocked and time.monotonic() - self._progress_at > PACE_STALL:
            print(f'play: no answer on {self._options.pace_by} for {PACE_STALL:g} s, going on',
                  flush=True)
            self._pace_floor = header_stamp(self._next[2])
            self._answered = None
            self._progress_at = time.monotonic()
            self._blocked = False
            self._step.trigger()

    def _paced_out(self, topic, data):
        """Return True when data is further ahead of the answers than --pace-window."""
        if not self._options.pace_by or not self._stamped[topic]:
            return False
        stamp = header_stamp(data)
        if stamp is None:
            return False
        if self._pace_floor is None:
            self._pace_floor = stamp
        reached = self._pace_floor if self._answered is None else \
            max(self._answered, self._pace_floor)
        return stamp > reached + self._options.pace_window * 1e9

    def _wait_for_subscribers(self):
        waiting = [topic for topic, publisher in self._topic_publishers.items()
                   if publisher.get_subscription_count() == 0]
        if self._options.pace_by and not self._subscribe_to_answers():
            waiting.append(self._options.pace_by)
        now = time.monotonic()
        if waiting and now - self._waiting_since < self._options.wait:
            time.sleep(STEP_PERIOD)
            return
        if self._matched_at is None:
            self._matched_at = now
            for topic in waiting:
                print(f'play: no subscriber on {topic} after {self._options.wait:g} s, '
                      'playing anyway', flush=True)
        if now - self._matched_at < MATCH_SETTLE:
            time.sleep(STEP_PERIOD)
            return
        self._started = self._progress_at = time.monotonic()
        self._restart()
        print('play: started', flush=True)

    def _restart(self):
        """Start a pass over the bag."""
        self._messages = self._reader.messages(connections=self._connections)
        self._next = next(self._messages, None)
        if self._next is None:
            self.finish(0)
            return
        if self._last_time is not None:   # a loop: continue the recorded time
            self._offset = self._last_time - self._next[1] + 1
        self._origin = (time.monotonic(), self._next[1] + self._offset)
        if self._first_time is None:
            self._first_time = self._origin[1]
        self._answered = self._pace_floor = None   # the header stamps start again

    def _publish_due(self):
        deadline = time.monotonic() + STEP_PERIOD
        rate = self._options.rate
        while self._next is not None:
            connection, timestamp, data = self._next
            recorded = timestamp + self._offset
            if rate > 0:
                wait = self._origin[0] + (recorded - self._origin[1]) * 1e-9 / rate \
                    - time.monotonic()
                if wait > deadline - time.monotonic():
                    time.sleep(max(0.0, deadline - time.monotonic()))
                    return
                if wait > 0:
                    time.sleep(wait)
            elif self._paced_out(connection.topic, data):
                self._blocked = True   # an answer (or the stall check) steps again
                return
            self._publish(connection.topic, recorded, data)
            self._next = next(self._messages, None)
            if self._next is None:
                if not self._options.loop:
                    self._published_at = time.monotonic()
                    self._flush()
                    self.finish(0)
                    return
                self._restart()
            if time.monotonic() > deadline:
                return

    def _publish(self, topic, recorded, data):
        if self._clock_publisher is not None and recorded != self._clock_time:
            self._clock_message.clock.sec, self._clock_message.clock.nanosec = divmod(
                recorded, 10**9)
            self._clock_publisher.publish(self._clock_message)
            self._clock_time = recorded
        self._topic_publishers[topic].publish(bytes(data))
        self.counts[topic] += 1
        self._last_time = recorded

    def _flush(self):
        """Wait (FLUSH_TIMEOUT in all) for the last acknowledgements: repairs need the process."""
        deadline = time.monotonic() + FLUSH_TIMEOUT
        for publisher in self._topic_publishers.values():
            publisher.wait_for_all_acked(
                Duration(nanoseconds=max(0, int((deadline - time.monotonic()) * 1e9))))

    def close(self):
        """Print what was played."""
        # Up to the last message sent (the acknowledgements after it are the transport's).
        elapsed = 0.0 if self._started is None else \
            (self._published_at or time.monotonic()) - self._started
        total = sum(self.counts.values())
        span = 0.0 if self._first_time is None else (self._last_time - self._first_time) * 1e-9
        print(f'play: {total} messages on {len(self.counts)} topics in {elapsed:.2f} s'
              + (f' ({span / elapsed:.1f}x the recorded time)' if elapsed > 0 and span > 0
                 else ''), flush=True)
        for topic, count in self.counts.items():
            print(f'  {topic}: {count}', flush=True)


def has_header(msgtype):
    """Return True if messages of msgtype start with a std_msgs/Header."""
    fields = message_class(msgtype).get_fields_and_field_types()
    return next(iter(fields.items()), None) == ('header', 'std_msgs/Header')


def header_stamp(data):
    """Return the header stamp (ns) of a serialized message that starts with one (CDR LE)."""
    if bytes(data[:2]) != CDR_LE or len(data) < 12:
        return None
    sec, nanosec = HEADER_STAMP.unpack_from(data, 4)
    return sec * 10**9 + nanosec


def replay_qos(connection, depth):
    """Return the QoS of a replayed topic: reliable, depth; transient local if recorded so."""
    offered = connection.ext.offered_qos_profiles
    transient = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL
                                      for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def parse_arguments(argv):
    """Return the options of the command line (ROS arguments removed)."""
    parser = argparse.ArgumentParser(
        prog='play', description='Replay a rosbag2 bag (MCAP) with its recorded timing, the '
        'stored CDR bytes as they are. Stop with Ctrl-C: the count per topic is printed.')
    parser.add_argument('bag', type=Path, metavar='BAG', help='bag directory')
    parser.add_argument('-r', '--rate', type=float, default=1.0, metavar='F',
                        help='speed factor of the recorded timing (default 1); 0: back to back '
                        '(a burst: lossless with --pace-by)')
    parser.add_argument('-l', '--loop', action='store_true', help='start again at the end')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock with the recorded times (for use_sim_time)')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='play only these topics (relative names are in /vdi)')
    parser.add_argument('--pace-by', metavar='TOPIC',
                        help='with --rate 0: stay at most --pace-window s of header stamps ahead '
                        "of TOPIC's newest, the consumer's answer (e.g. inclination): lossless "
                        'at the speed of the consumer')
    parser.add_argument('--pace-window', type=float, default=DEFAULT_PACE_WINDOW, metavar='S',
                        help='s of header stamps in flight with --pace-by (default %(default)g)')
    parser.add_argument('--queue', type=int, default=DEFAULT_QUEUE, metavar='N',
                        help='publisher queue depth per topic (default %(default)s)')
    parser.add_argument('--wait', type=float, default=DEFAULT_WAIT, metavar='S',
                        help='s to wait for a subscriber on every topic (default %(default)g)')
    options = parser.parse_args(argv)
    if not (options.rate >= 0 and options.rate < float('inf')):
        parser.error('--rate must be finite and >= 0')
    if options.queue < 1:
        parser.error('--queue must be >= 1')
    if not options.wait >= 0:
        parser.error('--wait must be >= 0')
    if options.pace_by and options.rate != 0:
        parser.error('--pace-by paces --rate 0 only')
    if not options.pace_window > 0:
        parser.error('--pace-window must be > 0')
    if options.pace_by and not options.pace_by.startswith('/'):
        options.pace_by = f'/vdi/{options.pace_by}'
    return options


def select_topics(reader, wanted, clock):
    """Return the bag topics to play; raise ValueError for a name the bag does not have."""
    recorded = sorted({c.topic for c in reader.connections})
    if wanted is None:
        topics = recorded
    else:
        absolute = [t if t.startswith('/') else f'/vdi/{t}' for t in wanted]
        missing = [t for t in absolute if t not in recorded]
        if missing:
            raise ValueError(f'no topic {", ".join(missing)} in the bag; it has '
                             + ', '.join(recorded))
        topics = absolute
    if clock and CLOCK_TOPIC in topics:
        raise ValueError(f'the bag has {CLOCK_TOPIC} itself: play it without --clock')
    return topics


def main(argv=None):
    """Play the bag; return the exit code (2 for a bag or topic that cannot be played)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    options = parse_arguments(remove_ros_args(argv))
    try:
        reader = Reader(options.bag)
        reader.open()
    except (ReaderError, OSError) as error:
        print(f'play: cannot read the bag {options.bag}: {error}', file=sys.stderr)
        return 2
    try:
        options.topics = select_topics(reader, options.topics, options.clock)
        for connection in reader.connections:
            if connection.topic in options.topics:
                message_class(connection.msgtype)
    except ValueError as error:
        print(f'play: {options.bag}: {error}', file=sys.stderr)
        return 2
    try:
        return run_tool(lambda context: Player(context, options, reader), argv)
    finally:
        reader.close()
