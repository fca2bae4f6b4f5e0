"""The QoS and event-handler choices every vdi node makes the same way."""

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import qos_profile_sensor_data, QoSProfile


def sensor_data_qos(depth):
    """Return the sensor-data profile (best effort, volatile) with a queue of depth."""
    return QoSProfile(depth=depth, reliability=qos_profile_sensor_data.reliability,
                      durability=qos_profile_sensor_data.durability,
                      history=qos_profile_sensor_data.history)


# No QoS event handlers on the nodes' endpoints, whatever their rate: each handler costs the
# executor 12-35 us on every wait of the node (measured), a tenth of a node's CPU at 1 kHz; a
# best-effort volatile reader matches any writer, and the other side still reports an
# incompatible QoS.
def quiet_publisher():
    """Return publisher event callbacks that install no handler."""
    return PublisherEventCallbacks(use_default_callbacks=False)


def quiet_subscription(**callbacks):
    """Return subscription event callbacks with only the handlers given (e.g. matched=...)."""
    return SubscriptionEventCallbacks(use_default_callbacks=False, **callbacks)


# rclpy's own endpoints of every node: the /parameter_events writer and, with use_sim_time, the
# /clock reader.
RCLPY_TOPICS = ('/parameter_events', '/clock')


def drop_rclpy_event_handlers(node):
    """
    Remove the default QoS event handlers rclpy installs on its own endpoints of node.

    They only log an incompatible QoS or type, and cost every wait of the executor as the
    nodes' own would (measured: three composed nodes in lockstep 198 -> 223 steps/s without
    them). Call after the node is built: a /clock reader made later keeps its handlers.
    """
    for endpoint in (*node.publishers, *node.subscriptions):
        if endpoint.topic_name in RCLPY_TOPICS:
            for handler in endpoint.event_handlers:
                node.remove_waitable(handler)
                handler.destroy()
            # destroy_publisher/destroy_subscription remove what is listed here once more.
            endpoint.event_handlers = []
