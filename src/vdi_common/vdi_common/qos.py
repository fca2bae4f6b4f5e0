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
