"""
Test node: publish vdi_msgs/Inclination on a topic, a counted burst or continuously.

usage: talker.py [--topic T] [--count N] [--rate HZ] [--ros-args ...]

With --count it waits for a subscriber, publishes N messages (theta = i / 1000, stamp i s,
every other field set to a distinct value), prints 'talker: published N' and keeps running until
Ctrl-C; without, it publishes at --rate until Ctrl-C.
"""

import argparse
import functools
import sys
import time

from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from vdi_common.node_main import run_node
from vdi_msgs.msg import Inclination

SUBSCRIBER_TIMEOUT = 60.0
# After the publisher sees the subscriber, the subscriber's side of the match may still be on
# its way; reliable messages sent before it completes could be lost.
MATCH_SETTLE = 1.0


def sample(index):
    """Return the index-th message: every field distinct and recognisable."""
    message = Inclination(
        status=Inclination.STATUS_DEGRADED, status_message='gyro stale', theta=index / 1000.0,
        theta_dot=0.25, theta_ddot=-0.5, g_tilde=9.81, phi=0.125, beta=float('nan'),
        theta_variance=1e-06, theta_dot_variance=2e-06, g_tilde_variance=3e-06)
    message.header.stamp.sec = index
    message.header.stamp.nanosec = 500
    message.header.frame_id = 'vdi_body'
    return message


class Talker(Node):
    """Publish Inclination messages (reliable, depth 10, as the contract's publishers)."""

    def __init__(self, options):
        super().__init__('talker', namespace='vdi')
        self._options = options
        self._publisher = self.create_publisher(Inclination, options.topic, 10)
        self._sent = 0
        self._matched_at = None
        self._started = time.monotonic()
        self._timer = self.create_timer(1.0 / options.rate, self._tick)
        self.get_logger().info(f'publishing on {self._publisher.topic_name}')

    def _tick(self):
        if self._options.count is None:
            self._publish()
            return
        if self._sent >= self._options.count:
            return
        if self._matched_at is None:
            if self._publisher.get_subscription_count() > 0:
                self._matched_at = time.monotonic()
            elif time.monotonic() - self._started > SUBSCRIBER_TIMEOUT:
                print('talker: no subscriber', flush=True)
                sys.exit(3)
            return
        if time.monotonic() - self._matched_at < MATCH_SETTLE:
            return
        self._publish()
        if self._sent == self._options.count:
            print(f'talker: published {self._sent}', flush=True)

    def _publish(self):
        self._publisher.publish(sample(self._sent))
        self._sent += 1


def main():
    """Run the talker until Ctrl-C."""
    parser = argparse.ArgumentParser(prog='talker.py')
    parser.add_argument('--topic', default='inclination')
    parser.add_argument('--count', type=int)
    parser.add_argument('--rate', type=float, default=50.0)
    options = parser.parse_args(remove_ros_args(sys.argv)[1:])
    return run_node(functools.partial(Talker, options))


if __name__ == '__main__':
    sys.exit(main())
