"""drop_rclpy_event_handlers: rclpy's handlers go, the node's stay, /clock still drives time."""

import time

from builtin_interfaces.msg import Time
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Empty
from vdi_common.qos import drop_rclpy_event_handlers
from vdi_common.testing import ros_context


def test_only_rclpy_endpoints_lose_their_handlers_and_sim_time_still_follows_clock():
    with ros_context() as context:
        node = Node('quiet', context=context,
                    parameter_overrides=[Parameter('use_sim_time', value=True)])
        own = node.create_publisher(Empty, 'own', 10)   # default callbacks: handlers
        assert own.event_handlers
        rclpy_handlers = [handler for endpoint in (*node.publishers, *node.subscriptions)
                          if endpoint.topic_name in ('/parameter_events', '/clock')
                          for handler in endpoint.event_handlers]
        assert len(rclpy_handlers) >= 2   # the writer's and the /clock reader's

        drop_rclpy_event_handlers(node)

        waitables = list(node.waitables)
        assert not [handler for handler in rclpy_handlers if handler in waitables]
        assert all(handler in waitables for handler in own.event_handlers)
        clock_writer = Node('clock_writer', context=context)
        publisher = clock_writer.create_publisher(Clock, '/clock', 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while node.get_clock().now().nanoseconds != 42 * 10**9 and time.monotonic() < deadline:
            publisher.publish(Clock(clock=Time(sec=42)))
            executor.spin_once(timeout_sec=0.05)
        assert node.get_clock().now().nanoseconds == 42 * 10**9
        executor.shutdown()
        clock_writer.destroy_node()
        node.destroy_node()   # removes what is left without tripping on the dropped handlers
