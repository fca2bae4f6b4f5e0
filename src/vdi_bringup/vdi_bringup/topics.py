"""
What the topic tools (`record`, `echo`) share: their node, main loop and subscription QoS.

The loop handles SIGINT and SIGTERM itself (rclpy's handlers are off): a signal only sets a flag,
checked between callbacks, so a callback is never cut short (a bag write half done).
"""

import os
import signal

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

from vdi_bringup.system import localhost_default

# How often a tool looks at its stop flag while no message arrives.
POLL_PERIOD = 0.1


class ToolNode(Node):
    """The node of a command-line tool, in namespace 'vdi'; finish(code) ends the run."""

    def __init__(self, name, context):
        """Create the node without /rosout and parameter services (tools need neither)."""
        super().__init__(name, namespace='vdi', context=context, enable_rosout=False,
                         start_parameter_services=False)
        self.exit_code = None

    def finish(self, exit_code=0):
        """End the run after this callback with exit_code."""
        self.exit_code = exit_code

    def drain(self, executor):
        """Take what has arrived before the stop; called once after the run (default: nothing)."""

    def close(self):
        """Release what the tool holds; called once after the run, before destroy_node."""

    def topic_types(self, topic):
        """Return the types the graph knows for topic (empty while it is not there)."""
        return dict(self.get_topic_names_and_types()).get(topic, [])


def run_tool(make_node, argv):
    """Spin make_node(context) until it finishes or SIGINT/SIGTERM; return its exit code."""
    localhost_default(os.environ)
    context = Context()
    # rcl skips the program name; ROS arguments (--ros-args ...) apply to the tool's node.
    rclpy.init(args=['vdi_tool', *argv], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    stop_signals = []
    previous = {number: signal.signal(number, lambda received, _: stop_signals.append(received))
                for number in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = make_node(context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        while node.exit_code is None and not stop_signals:
            executor.spin_once(timeout_sec=POLL_PERIOD)
        node.drain(executor)
        executor.shutdown()
        return 0 if node.exit_code is None else node.exit_code
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        context.try_shutdown()
        for number, handler in previous.items():
            signal.signal(number, handler)


def subscription_qos(publishers, depth):
    """
    Return a subscription QoS that matches every publisher in publishers (TopicEndpointInfo).

    Reliable when all publishers are (lossless recording), else best effort; transient local
    when all are (latched data arrives), else volatile. Without publishers: best effort, which
    matches any publisher that comes later.
    """
    reliable = bool(publishers) and all(
        p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    transient = bool(publishers) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def offered_qos(publishers):
    """Return the QoS of publishers as rosbags Qos, for the bag's offered_qos_profiles."""
    def duration(value):
        return QosTime(*divmod(value.nanoseconds, 10**9))

    return [Qos(history=QosHistory(int(q.history)), depth=q.depth,
                reliability=QosReliability(int(q.reliability)),
                durability=QosDurability(int(q.durability)),
                deadline=duration(q.deadline), lifespan=duration(q.lifespan),
                liveliness=QosLiveliness(int(q.liveliness)),
                liveliness_lease_duration=duration(q.liveliness_lease_duration),
                avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)
            for q in (p.qos_profile for p in publishers)]
