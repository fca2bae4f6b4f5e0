"""
The sim -> estimator -> controller pipeline in bare rclpy: load_bench's reference floor.

usage: python bench/bare_pipeline.py sim RATE_HZ | estimator | controller | composed RATE_HZ

The shape and topics of the vdi nodes, without their work: `sim` publishes, every 1/RATE_HZ s
(steady-clock timer), three sensor_msgs/Imu (imu/front, imu/rear, gyro) and a truth stamped on
the grid epoch + k / RATE_HZ of the wall clock (a late tick catches up like the vdi sim's), and
reads the efforts; like the vdi sim it starts once every sensor topic has a reader and the
effort a writer. `estimator` takes the three Imu (raw) and publishes one Inclination when a set
is complete, and reads the efforts; `controller` answers each Inclination with an
EffortCommand of its stamp. `composed` runs the three in one process, the composed layout's
reference. Same QoS as the vdi nodes, one SingleThreadedExecutor per process
(vdi_common.node_main), namespace /vdi. What a vdi layout costs above these is the nodes' own
work.
"""

from functools import partial
import sys
import time

from load_bench import stamp_ns
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu
from vdi_common.node_main import run_node, run_nodes
from vdi_common.qos import quiet_publisher, quiet_subscription, sensor_data_qos
from vdi_common.stamps import set_nanoseconds
from vdi_msgs.msg import EffortCommand, Inclination, PendulumState
from vdi_sim.timing import CATCH_UP_SAMPLES

SENSOR_TOPICS = ('imu/front', 'imu/rear', 'gyro')
DEPTH = 1000   # the estimator's queue_depth and the controller's input depth
START_POLL_S = 0.1


class BareSim(Node):
    """A timer publishing one sample set (three Imu and the truth) per tick."""

    def __init__(self, rate_hz, **node_options):
        super().__init__('bare_sim', namespace='vdi', **node_options)
        self._rate_hz = rate_hz
        self._period_ns = round(1e9 / rate_hz)
        self._epoch_ns = self._sample = None
        self._imu, self._truth = Imu(), PendulumState()
        self._sensor_publishers = [self.create_publisher(Imu, topic, 10,
                                                         event_callbacks=quiet_publisher())
                                   for topic in SENSOR_TOPICS]
        self._truth_publisher = self.create_publisher(PendulumState, 'truth', 10,
                                                      event_callbacks=quiet_publisher())
        self._effort_subscription = self.create_subscription(
            EffortCommand, 'effort', lambda msg: None, 10, event_callbacks=quiet_subscription())
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._gate = self.create_timer(START_POLL_S, self._on_gate, clock=self._steady)

    def _on_gate(self):
        if (all(p.get_subscription_count() for p in self._sensor_publishers)
                and self._effort_subscription.get_publisher_count()):
            self.destroy_timer(self._gate)
            self._epoch_ns, self._sample = time.time_ns(), -1
            self.create_timer(1.0 / self._rate_hz, self._on_tick, clock=self._steady)

    def _on_tick(self):
        # Like the vdi sim, a late tick publishes the sets it missed, up to CATCH_UP_SAMPLES.
        due = (time.time_ns() - self._epoch_ns) // self._period_ns
        for sample in range(max(self._sample + 1, due - CATCH_UP_SAMPLES + 1), due + 1):
            self._publish(self._epoch_ns + sample * self._period_ns)
        self._sample = max(self._sample, due)

    def _publish(self, stamp_ns):
        set_nanoseconds(self._imu.header.stamp, stamp_ns)
        set_nanoseconds(self._truth.header.stamp, stamp_ns)
        for publisher in self._sensor_publishers:
            publisher.publish(self._imu)
        self._truth_publisher.publish(self._truth)


class BareEstimator(Node):
    """One Inclination per complete set of the three Imu stamps."""

    def __init__(self, **node_options):
        super().__init__('bare_estimator', namespace='vdi', **node_options)
        self._seen = {}   # stamp -> how many of the three sensors arrived
        self._inclination = Inclination()
        self._publisher = self.create_publisher(Inclination, 'inclination', DEPTH)
        self.create_subscription(EffortCommand, 'effort', lambda msg: None, DEPTH,
                                 event_callbacks=quiet_subscription())
        for topic in SENSOR_TOPICS:
            self.create_subscription(Imu, topic, self._on_imu, sensor_data_qos(DEPTH), raw=True,
                                     event_callbacks=quiet_subscription())

    def _on_imu(self, raw):
        stamp = stamp_ns(raw)
        count = self._seen.get(stamp, 0) + 1
        if count < len(SENSOR_TOPICS):
            self._seen[stamp] = count
            return
        self._seen.pop(stamp, None)
        # Sets a lost message left incomplete are forgotten once a later one is whole.
        for old in [s for s in self._seen if s < stamp]:
            del self._seen[old]
        set_nanoseconds(self._inclination.header.stamp, stamp)
        self._publisher.publish(self._inclination)


class BareController(Node):
    """An EffortCommand of its stamp for each Inclination."""

    def __init__(self, **node_options):
        super().__init__('bare_controller', namespace='vdi', **node_options)
        self._effort = EffortCommand()
        self._publisher = self.create_publisher(EffortCommand, 'effort', 10,
                                                event_callbacks=quiet_publisher())
        self.create_subscription(Inclination, 'inclination', self._on_inclination,
                                 sensor_data_qos(DEPTH), event_callbacks=quiet_subscription())

    def _on_inclination(self, msg):
        self._effort.header.stamp = msg.header.stamp
        self._publisher.publish(self._effort)


def main(argv=None):
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ['sim'] and len(args) == 2:
        return run_node(partial(BareSim, float(args[1])), args=[])
    if args[:1] == ['composed'] and len(args) == 2:
        return run_nodes([partial(BareSim, float(args[1])), BareEstimator, BareController],
                         args=[])
    if args in (['estimator'], ['controller']):
        return run_node(BareEstimator if args[0] == 'estimator' else BareController, args=[])
    print(__doc__.strip())
    return 0 if args[:1] in (['-h'], ['--help']) else 2


if __name__ == '__main__':
    sys.exit(main())
