"""
Print the messages of a topic, like `ros2 topic echo`.

usage: echo TOPIC [--type T] [--once] [--csv] [--field PATH ...] [--timeout S] [--ros-args ...]

YAML per message (``field: value``, nested messages indented, arrays as lists), ``---`` between
messages. --field prints only that field (a dotted path such as header.stamp.sec, theta or
theta_hat[1]; repeat it for several); --csv prints one line per message under a header line of
column names (the scalar leaves; arrays element by element). The type comes from the graph (the
tool waits up to --timeout for the topic) unless --type gives it. Relative names are in /vdi.
"""

import argparse
import sys
import time

from rclpy.utilities import remove_ros_args

from vdi_bringup.message_text import (check_path, csv_cell, flatten, get_field, message_class,
                                      to_plain, to_yaml)
from vdi_bringup.topics import run_tool, subscription_qos, ToolNode

GRAPH_PERIOD = 0.1
QUEUE = 100


class Echo(ToolNode):
    """Subscribe to one topic once its type is known and print each message."""

    def __init__(self, context, options):
        """Resolve the topic; subscribe now if its type is given, else wait for it."""
        super().__init__('vdi_echo', context)
        self._options = options
        self._topic = self.resolve_topic_name(options.topic)
        self._header = None
        self._subscription = None
        self._deadline = time.monotonic() + options.timeout
        self._waiting_said = False
        if options.type:
            self._subscribe(options.type)
        else:
            self._graph_timer = self.create_timer(GRAPH_PERIOD, self._look_for_topic)
            self._look_for_topic()

    def _look_for_topic(self):
        if self._subscription is not None or self.exit_code is not None:
            return
        types = self.topic_types(self._topic)
        if len(types) == 1:
            self._graph_timer.cancel()
            self._subscribe(types[0])
        elif len(types) > 1:
            self._fail(f'{self._topic} has several types ({", ".join(types)}): give one with '
                       '--type')
        elif time.monotonic() > self._deadline:
            self._fail(f'topic {self._topic} did not appear within {self._options.timeout:g} s '
                       '(is its publisher running, in this ROS_DOMAIN_ID? --type T waits without '
                       'a time limit)')
        elif not self._waiting_said:
            self._waiting_said = True
            print(f'echo: waiting for topic {self._topic} ...', file=sys.stderr, flush=True)

    def _subscribe(self, type_name):
        try:
            message_type = message_class(type_name)
            for path in self._options.field or ():
                check_path(message_type, path)
        except ValueError as error:
            self._fail(str(error), exit_code=2)
            return
        qos = subscription_qos(self.get_publishers_info_by_topic(self._topic), QUEUE)
        self._subscription = self.create_subscription(message_type, self._topic, self._print,
                                                      qos)

    def _fail(self, reason, exit_code=1):
        print(f'echo: {reason}', file=sys.stderr, flush=True)
        self.finish(exit_code)

    def _print(self, message):
        if self.exit_code is not None:
            return
        try:
            text = self._csv_line(message) if self._options.csv else self._yaml(message)
        except ValueError as error:
            self._fail(str(error))
            return
        print(text, flush=True)
        if self._options.once:
            self.finish(0)

    def _selected(self, message):
        """Return the printed part: the message, or {path: value} of the --field paths."""
        if not self._options.field:
            return message
        return {path: get_field(message, path) for path in self._options.field}

    def _yaml(self, message):
        selected = self._selected(message)
        if isinstance(selected, dict) and len(selected) == 1:
            selected = next(iter(selected.values()))
        elif isinstance(selected, dict):
            selected = {path: to_plain(value) for path, value in selected.items()}
        return to_yaml(selected) + '---'

    def _csv_line(self, message):
        selected = self._selected(message)
        if isinstance(selected, dict):
            columns = [cell for path, value in selected.items() for cell in flatten(value, path)]
        else:
            columns = flatten(selected)
        header = ','.join(path for path, _ in columns)
        line = ','.join(csv_cell(value) for _, value in columns)
        if header == self._header:
            return line
        if self._header is not None:
            print('echo: the columns changed (a sequence changed length): new header',
                  file=sys.stderr, flush=True)
        self._header = header
        return header + '\n' + line


def parse_arguments(argv):
    """Return the options of the command line (ROS arguments removed)."""
    parser = argparse.ArgumentParser(
        prog='echo', description='Print the messages of a topic (YAML, or CSV with --csv). '
        'Relative names are in /vdi.')
    parser.add_argument('topic', help='topic name, e.g. inclination or /vdi/inclination')
    parser.add_argument('-t', '--type', help='message type, e.g. vdi_msgs/msg/Inclination '
                        '(default: from the graph)')
    parser.add_argument('--once', action='store_true', help='print one message and exit')
    parser.add_argument('--csv', action='store_true',
                        help='one line per message, after a header line of column names')
    parser.add_argument('-f', '--field', action='append', metavar='PATH',
                        help='print only this field (e.g. header.stamp.sec, theta, '
                        'theta_hat[1]); repeat for several')
    parser.add_argument('--timeout', type=float, default=10.0, metavar='S',
                        help='wait at most S s for the topic to appear (default %(default)s)')
    return parser.parse_args(argv)


def main(argv=None):
    """Run the echo; return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    options = parse_arguments(remove_ros_args(argv))
    return run_tool(lambda context: Echo(context, options), argv)
