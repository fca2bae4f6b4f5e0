"""One DiagnosticStatus per node on /diagnostics at 1 Hz (diagnostic_updater is not a wheel)."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from vdi_common.qos import quiet_publisher

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


class DiagnosticsPublisher:
    """Publish what report() returns: (level, message, {key: value}), every period seconds."""

    def __init__(self, node, report, period=1.0):
        self._node = node
        self._report = report
        self._publisher = node.create_publisher(
            DiagnosticArray, '/diagnostics', 10, event_callbacks=quiet_publisher())
        self._timer = node.create_timer(period, self.publish)

    def publish(self):
        level, message, values = self._report()
        status = DiagnosticStatus(
            level=level, name=self._node.get_fully_qualified_name(), message=message,
            hardware_id=self._node.get_name(),
            values=[KeyValue(key=key, value=str(value)) for key, value in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)
