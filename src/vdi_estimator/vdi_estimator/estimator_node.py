"""ROS 2 node vdi_estimator (placeholder until its issue lands)."""

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def main(args=None):
    rclpy.init(args=args)
    node = Node('vdi_estimator', namespace='vdi')
    node.get_logger().info('vdi_estimator is a placeholder: it publishes nothing yet')
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
