"""
ROS 2 node vdi_estimator: inclination from the imu/front, imu/rear and gyro streams.

The contract is ros-api.md; this docstring documents what it leaves to the node.

Inputs: sensor_msgs/Imu, sensor-data QoS with depth `queue_depth` (1000: a stall of 1 s at 1 kHz
loses nothing), taken serialized and read in place (`read_imu`). A message whose frame_id is not
the configured one (`front_frame_id`, `rear_frame_id`, `gyro_frame_id`), or whose stamp is more
than `max_future` s ahead of the node clock, is rejected: counted, warned about (throttled), never
used. The future check is skipped while the node clock reads zero (use_sim_time before the first
/clock message). Readings are used as they come: a non-finite value or an invalid variance
(negative or non-finite diagonal element) reaches the estimator, which publishes INVALID with the
reason, and is counted as 'flagged'. A covariance marked unknown, element 0 = -1 or all zero
(REP-145), is replaced by `accel_noise_variance` / `gyro_noise_variance` on each axis and counted;
the status is not affected.

Mounting: each reading is rotated into vdi_body first, v_body = R v_sensor with R of
`front_rotation`, `rear_rotation`, `gyro_rotation` (vdi_common.mounting), and so is its
covariance, R Sigma R^T; a change applies from the next message. The gyro's pitch rate is then
(R omega)_y: an unrotated gyro uses only angular_velocity.y. The estimators take per-axis
variances, so only the diagonal of the rotated covariance is used: this neglects the correlation
between body axes that a sensor with unequal (or correlated) axis noise gets from a rotation; for
equal noise on every axis, the usual datasheet case, R Sigma R^T = Sigma and nothing is lost.
The accelerometer and gyro biases are subtracted after the rotation, in vdi_body.
A rotation that is wrong or not configured is flagged by `mounting_check.MountingMonitor` (the
rigid-body consistency of the last 0.5 s of body-frame readings): DEGRADED with the failing
checks named, counted per check, and described in /diagnostics ('mounting').

Synchronization is `sync.StampSynchronizer` (`sync_tolerance`, `gyro_timeout`, and `max_future`
as its tolerance of a stamp ahead of the other inputs): duplicate, out-of-order, future,
unmatched and overflowing samples are dropped and counted per reason. When both
accelerometers jump back by more than `max_future` (a restarted simulator, a looped bag), the
synchronizer and the estimator start afresh.

Effort: the commands on `effort` (vdi_msgs/EffortCommand, the controller's output, reliable,
depth `queue_depth`) of the configured `actuation` are kept (`applied_effort.EffortHistory`);
each set is estimated with the newest one stamped before it, the effort the plant held over the
interval (the fused estimator models its steps; in acceleration mode β is told the force), zero
before the first while the effort has a publisher, unknown (none is passed) while it has none.
Commands of another mode or not finite are rejected, counted and warned about. With
`effort_wait` > 0 (lockstep loops, replays) and while the effort has a publisher, a set waits up
to that long for the command answering the previous set, so that the estimate never depends on
which of the two arrives first; a wait that times out is warned about and the following sets do
not wait until the controller answers the latest set again. In real time (0, the default) the
newest command received is taken: the plant does not wait either.

Output: one vdi_msgs/Inclination per synchronized set, stamped with the front stamp, frame
`body_frame_id`; status and message come from the estimator (estimate.py): INVALID for
non-finite readings, invalid variances, g_tilde < min_g_tilde; DEGRADED for a stale gyro (no gyro
sample within gyro_timeout: theta_dot from the accelerometers), out-of-plane motion and readings
inconsistent with the mounting (added by the node, after the estimator's reasons). Geometry
faults are parameter errors: rejected at start-up (exit 2) and at run time. An accelerometer that
is silent gives no sets, hence no inclination; /diagnostics says which.

/diagnostics (1 Hz): input and output rates, sets per status, drops, rejections and flags per
topic and reason, the current status, and the latency from sample stamp to publication (node
clock; p50, p99, max of the last period; meaningful when the inputs are stamped with the node's
clock). ERROR while an accelerometer has been silent for SILENT_AFTER s or the last set was
INVALID; WARN while the gyro is silent, the last set was DEGRADED or samples were dropped or
rejected in the last period.

Two axes (`axes: 2`, vdi-model.md section 9): imu/left (frame `left_frame_id`, rotated by
`left_rotation`, checked as the other inputs) is matched to each synchronized set by
`left_sync.LeftMatcher`, and every set also gives a vdi_msgs/TwoAxisInclination on
`two_axis_inclination` (same stamp, depth `queue_depth`) from `two_axis.TwoAxisClosedForm`
(`readings.estimate_two_axis_set`), after its inclination. Without imu/left (no publisher, or
LEFT stale for `gyro_timeout` of sample time) a set is not held back: the roll acceleration
comes from the gyro's derivative, DEGRADED with that reason, and /diagnostics WARNs and counts
the sets without LEFT. A set whose LEFT is expected waits for it, as a pair for its gyro.

Calibration services (std_srvs/Trigger), for a body at rest:
- `estimator/calibrate_gyro`: the mean gyro rate over `calibration_duration` s becomes `gyro_bias`.
- `estimator/calibrate_accelerometers`: at rest f_front - f_rear must be zero; the mean difference
  b is split evenly and the common-mode part of the current biases kept:
  accel_bias_front = c + b/2, accel_bias_rear = c - b/2, with c the mean of the current two.
The results are set as parameters (so they can be saved to YAML) and apply from the next set.
The service callbacks are coroutines in their own callback group: each awaits a future that the
sample stream completes once `calibration_duration` s of sample stamps are collected, so the
SingleThreadedExecutor keeps processing samples while a calibration runs, and the response is sent
when it is done. A steady-clock time-out (2 calibration_duration + 1 s of wall time) ends it when
samples stop. The body counts as moving when the standard deviation of a channel exceeds 3 times
its reported noise plus `rest_gyro_tolerance` / `rest_accel_tolerance`; the calibration is then
refused, and so is a second request while one is running.
"""

from collections import Counter, deque
from dataclasses import replace
from functools import partial
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger
from vdi_common.activity import Activity
from vdi_common.diagnostics import DiagnosticsPublisher
from vdi_common.mounting import Mounting
from vdi_common.node_main import run_node
from vdi_common.parameters import ParameterTable
from vdi_common.qos import quiet_publisher, quiet_subscription, sensor_data_qos
from vdi_common.stamps import NANOSECONDS
from vdi_estimator.applied_effort import EffortHistory, REJECT_MODE, REJECT_NON_FINITE
from vdi_estimator.calibration import RestCalibration
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from vdi_estimator.imu_wire import imu_values, NotLittleEndianCdr, read_imu
from vdi_estimator.inclination import INCLINATION_FIELDS, TWO_AXIS_INCLINATION_FIELDS
from vdi_estimator.left_sync import LEFT_DROP_REASONS
from vdi_estimator.mounting_check import CHECKS, mounting_status, MountingMonitor
from vdi_estimator.parameters import build_estimator, build_synchronizer, ESTIMATOR_KEYS
from vdi_estimator.parameters import build_left_matcher, build_two_axis_estimator
from vdi_estimator.parameters import ESTIMATOR_SCHEMA, NO_ACTUATION, SYNC_KEYS, TWO_AXIS_KEYS
from vdi_estimator.readings import accel_input, check_mounting, estimate_set
from vdi_estimator.readings import estimate_two_axis_set
from vdi_estimator.readings import FLAG_REASONS, gyro_input
from vdi_estimator.readings import RestartDetector
from vdi_estimator.sync import DROP_REASONS, SOURCES
from vdi_msgs.msg import EffortCommand, Inclination, TwoAxisInclination

TOPICS = {'front': 'imu/front', 'rear': 'imu/rear', 'gyro': 'gyro'}
LEFT = 'left'
INPUT_TOPICS = dict(TOPICS, left='imu/left')   # with axes 2
STATUS_NAMES = {STATUS_OK: 'OK', STATUS_DEGRADED: 'DEGRADED', STATUS_INVALID: 'INVALID'}
REJECT_REASONS = ('wrong_frame_id', 'future_stamp', 'malformed')
SILENT_AFTER = 1.0        # s of wall time without a message: the input is silent
LOG_PERIOD = 5.0          # s between two logs of the same kind


class EstimatorNode(Node):
    """The vdi_estimator node; see the module docstring."""

    def __init__(self, **node_options):
        """Declare and check the parameters, then create the topics, services and timers."""
        super().__init__('vdi_estimator', namespace='vdi', **node_options)
        self._table = ParameterTable(ESTIMATOR_SCHEMA)
        values = self._table.declare(self)
        self._estimator = self._sync = self._estimator_args = self._sync_args = None
        self._axes = values['axes']
        self._two_axis = self._two_axis_args = self._left_matcher = None
        self._two_axis_message = TwoAxisInclination()
        self._last_two_axis = (None, '')   # status and message of the latest two-axis set
        self._mountings = self._monitor = self._monitor_args = None
        self._actuation = self._efforts = self._restart = None
        self._pending = deque()       # sets waiting for the effort answering the previous one
        self._previous_stamp_ns = None
        self._effort_late = False     # a wait timed out: no waiting until the controller answers
        self._retired_drops = Counter()
        self._message = Inclination()
        # One-shot: started when a set begins to wait for its effort (steady clock: wall time).
        self._effort_timer = self.create_timer(
            1.0, self._on_effort_wait_over, clock=Clock(clock_type=ClockType.STEADY_TIME),
            autostart=False)
        self._apply(values)
        self.add_post_set_parameters_callback(lambda _: self._apply(self._table.values))

        # Kinds: ('received', source), ('rejected', source, reason), ('flagged', source,
        # reason), ('status', status), 'published', 'problems' (drops and rejections).
        self._activity = Activity(self.get_logger(), LOG_PERIOD)
        self._last_arrival = {}
        self._last_status = None
        self._last_message = ''
        self._clock_ns = 0
        self._ages_ns = []   # node clock at publish minus sample stamp, this period
        self._calibration = None
        self._calibration_done = None
        self._started = time.monotonic()

        depth = values['queue_depth']
        self._publisher = self.create_publisher(
            Inclination, 'inclination', depth, event_callbacks=quiet_publisher())
        # Reliable and as deep as the inputs: a replay sends the efforts as fast as the samples.
        self._effort_subscription = self.create_subscription(
            EffortCommand, 'effort', self._on_effort, depth, event_callbacks=quiet_subscription())
        self._subscriptions_by_source = {
            source: self.create_subscription(
                Imu, TOPICS[source],
                partial(self._on_gyro if source == 'gyro' else self._on_accel, source),
                sensor_data_qos(depth), raw=True, event_callbacks=quiet_subscription())
            for source in SOURCES}
        if self._axes == 2:
            self._two_axis_publisher = self.create_publisher(
                TwoAxisInclination, 'two_axis_inclination', depth,
                event_callbacks=quiet_publisher())
            self._left_subscription = self.create_subscription(
                Imu, INPUT_TOPICS[LEFT], partial(self._on_accel, LEFT), sensor_data_qos(depth),
                raw=True, event_callbacks=quiet_subscription())
        services = ReentrantCallbackGroup()
        self._calibration_services = [
            self.create_service(Trigger, 'estimator/calibrate_gyro',
                                partial(self._calibrate, 'gyro'), callback_group=services),
            self.create_service(Trigger, 'estimator/calibrate_accelerometers',
                                partial(self._calibrate, 'accelerometers'),
                                callback_group=services)]
        self._diagnostics = DiagnosticsPublisher(self, self._report)
        self.get_logger().info(
            f"mode {values['mode']}, actuation {values['actuation']}, "
            f"l = {values['sensor_distance']} m, "
            f"d = {values['sensor_baseline']} m, axes {self._axes}; inputs "
            + ', '.join(self.resolve_topic_name(topic) for topic in self._input_topics()))

    def _input_topics(self):
        return INPUT_TOPICS.values() if self._axes == 2 else TOPICS.values()

    # Parameters -----------------------------------------------------------------------------

    def _apply(self, values):
        """Take over the parameter values; rebuild the estimator and synchronizer if needed."""
        self._frame_ids = {source: values[f'{source}_frame_id'] for source in (*SOURCES, LEFT)}
        self._accel_bias = (values['accel_bias_front'], values['accel_bias_rear'])
        two_axis_args = {key: values[key] for key in TWO_AXIS_KEYS}
        if two_axis_args != self._two_axis_args:
            self._drain(force=True)
            self._two_axis = build_two_axis_estimator(values)
            self._two_axis_args = two_axis_args
        self._accel_default = values['accel_noise_variance']
        self._gyro_default = values['gyro_noise_variance']
        self._max_future_ns = int(values['max_future'] * 1e9)
        if self._restart is None:
            self._restart = RestartDetector(values['max_future'])
        self._restart.max_future = values['max_future']
        estimator_args = {key: values[key] for key in ESTIMATOR_KEYS}
        if estimator_args != self._estimator_args:
            self._drain(force=True)
            self._estimator = build_estimator(values)
            self._estimator_args = estimator_args
        if values['actuation'] != self._actuation:
            self._actuation = values['actuation']
            self._efforts = (None if self._actuation == NO_ACTUATION
                             else EffortHistory(self._actuation))
        self._effort_wait = values['effort_wait']
        if self._effort_wait > 0.0:
            self._effort_timer.timer_period_ns = round(self._effort_wait * NANOSECONDS)
        sync_args = {key: values[key] for key in SYNC_KEYS}
        if sync_args != self._sync_args:
            self._retire_synchronizer()
            self._sync = build_synchronizer(values)
            self._left_matcher = build_left_matcher(values)
            self._sync_args = sync_args
        self._message.header.frame_id = values['body_frame_id']
        mountings = {source: Mounting(values[f'{source}_rotation']) for source in SOURCES}
        monitor_args = ([m.rpy for m in mountings.values()], values['sensor_distance'],
                        values['sensor_baseline'])
        self._left_mounting = Mounting(values['left_rotation'])
        if monitor_args != self._monitor_args:
            self._mountings = mountings
            self._monitor = MountingMonitor((values['sensor_distance'],
                                             values['sensor_baseline']))
            self._monitor_args = monitor_args
            self._mounting_failed = ()

    def _retire_synchronizer(self):
        """Keep the drop counts of the synchronizer about to be replaced."""
        if self._sync is not None:
            for source, reasons in self._sync.drops.items():
                for reason, count in reasons.items():
                    self._retired_drops[source, reason] += count

    def _drops(self):
        """Return the drop counts {(source, reason): n} since start-up."""
        drops = Counter(self._retired_drops)
        for source, reasons in self._sync.drops.items():
            for reason, count in reasons.items():
                drops[source, reason] += count
        return drops

    # Inputs ---------------------------------------------------------------------------------

    def _on_accel(self, source, data):
        self._on_reading(source, data, accel_input, self._accel_default)

    def _on_gyro(self, source, data):
        self._on_reading(source, data, gyro_input, self._gyro_default)

    def _on_reading(self, source, data, to_input, default_variance):
        sample = self._accept(source, data)
        if sample is None:
            return
        stamp, values = sample
        mounting = self._left_mounting if source == LEFT else self._mountings[source]
        reading, flags = to_input(values, default_variance, mounting)
        for reason, detail in flags:
            if reason == 'unknown_covariance':   # normal for many drivers: counted only
                self._activity.count(('flagged', source, reason))
            else:
                self._activity.count_and_warn(
                    ('flagged', source, reason),
                    f'{INPUT_TOPICS[source]}: {detail}, the set is INVALID')
        if source == LEFT:
            self._publish_two_axis(self._left_matcher.push_left(
                stamp[0] + stamp[1] * 1e-9, reading, self._left_expected()))
        else:
            self._push(source, stamp, reading)

    def _accept(self, source, data):
        """Return ((sec, nanosec), values) of a serialized Imu if it is acceptable, else None."""
        self._activity.count(('received', source))
        self._last_arrival[source] = time.monotonic()
        try:
            try:
                sec, nanosec, frame_id, values = read_imu(data)
            except NotLittleEndianCdr:
                sec, nanosec, frame_id, values = imu_values(deserialize_message(data, Imu))
        except Exception as error:   # rclpy raises several kinds, none of them documented
            self._reject(source, 'malformed', str(error))
            return None
        if frame_id != self._frame_ids[source]:
            self._reject(source, 'wrong_frame_id',
                         f"frame_id '{frame_id}', expected '{self._frame_ids[source]}'")
            return None
        lead = self._lead_ns(sec * 1_000_000_000 + nanosec)
        if lead > self._max_future_ns:
            self._reject(source, 'future_stamp',
                         f'stamp {lead * 1e-9:.3f} s ahead of the node clock')
            return None
        return (sec, nanosec), values

    def _lead_ns(self, stamp_ns):
        """Return how far stamp_ns is ahead of the node clock, 0 while the clock reads zero."""
        # The clock moves forward: a stamp within max_future of an earlier reading is within it
        # of now, so the clock is only read when that is not so (and each second, for jumps).
        lead = stamp_ns - self._clock_ns
        if lead > self._max_future_ns:
            self._clock_ns = self.get_clock().now().nanoseconds
            lead = stamp_ns - self._clock_ns if self._clock_ns > 0 else 0
        return lead

    def _reject(self, source, reason, detail):
        self._activity.count('problems')
        self._activity.count_and_warn(('rejected', source, reason),
                                      f'{INPUT_TOPICS[source]}: rejected, {detail}')

    def _push(self, source, stamp, data):
        t = stamp[0] + stamp[1] * 1e-9
        if self._restart.jumped_back(source, t):
            self.get_logger().warning(
                f'sample stamps jumped back to {t:.3f} s: restarting the synchronizer and '
                'the estimator')
            self._drain(force=True)
            self._sync.reset()
            self._estimator.reset()
            self._two_axis.reset()
            self._left_matcher.reset()
            self._monitor.reset()
            if self._efforts is not None:
                self._efforts.reset()
            self._previous_stamp_ns = None
        self._pending.extend(self._sync.push(source, t, (stamp, data)))
        self._drain()

    def _on_effort(self, msg):
        if self._efforts is None:
            return
        self._activity.count('efforts_received')
        stamp_ns = msg.header.stamp.sec * NANOSECONDS + msg.header.stamp.nanosec
        reason = self._efforts.offer(msg.mode, msg.effort, stamp_ns)
        if reason:
            detail = (f'mode {msg.mode}, but actuation is {self._actuation}'
                      if reason == REJECT_MODE else f'{msg.effort} is not finite')
            self._activity.count_and_warn(('effort_rejected', reason),
                                          f'effort: rejected, {detail}; the estimator goes on '
                                          'without it')
            return
        if self._effort_late and self._efforts.answered(self._previous_stamp_ns or 0):
            self._effort_late = False
        self._drain()

    def _on_effort_wait_over(self):
        self._effort_timer.cancel()
        if self._pending:
            self._activity.count_and_warn(
                'effort_waits_timed_out',
                f'no effort answered the set stamped {self._previous_stamp_ns * 1e-9:.6f} s '
                f'within effort_wait {self._effort_wait:g} s: estimating with the effort held '
                'before it, and without waiting until the controller answers again')
            self._effort_late = True
            self._drain(force=True)

    def _drain(self, force=False):
        """Estimate the pending sets in order; a set may wait for the previous one's effort."""
        while self._pending:
            if not force and self._must_wait():
                if self._effort_timer.is_canceled():
                    self._effort_timer.reset()
                return
            if self._effort_wait > 0.0:   # no timer to stop in real time: keep the path lean
                self._effort_timer.cancel()
            self._publish(self._pending.popleft())

    def _must_wait(self):
        """Return True while the command answering the previous set may still come."""
        return (self._efforts is not None and self._effort_wait > 0.0 and not self._effort_late
                and self._previous_stamp_ns is not None
                and not self._efforts.answered(self._previous_stamp_ns)
                and self._effort_subscription.get_publisher_count() > 0)

    def _held_effort(self, stamp_ns):
        """Return the effort held before the set stamped stamp_ns; None while nobody commands."""
        if self._efforts is None or not (self._efforts.commanded
                                         or self._effort_subscription.get_publisher_count()):
            return None
        return self._efforts.held_before(stamp_ns)

    # Output ---------------------------------------------------------------------------------

    def _publish(self, sample_set):
        sec, nanosec = sample_set.front[0]
        stamp_ns = sec * NANOSECONDS + nanosec
        effort = self._held_effort(stamp_ns)
        self._previous_stamp_ns = stamp_ns
        estimate = self._check_mounting(sample_set,
                                        estimate_set(self._estimator, sample_set, effort))
        msg = self._message
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = nanosec
        INCLINATION_FIELDS.to_message(estimate, msg)
        self._publisher.publish(msg)
        self._ages_ns.append(self.get_clock().now().nanoseconds - sec * NANOSECONDS - nanosec)
        self._activity.count('published')
        self._activity.count(('status', estimate.status))
        if estimate.status != self._last_status or estimate.message != self._last_message:
            self._log_status_change(estimate)
        if self._axes == 2:
            self._publish_two_axis(self._left_matcher.push_set(sample_set.stamp, sample_set,
                                                               self._left_expected()))
        if self._calibration is not None and self._calibration.add(
                sample_set.stamp, sample_set.front[1], sample_set.rear[1],
                sample_set.gyro[1][:2] if sample_set.gyro_valid else None):
            self._finish_calibration(True)

    def _left_expected(self):
        """Return True while imu/left has a publisher: a set then waits for its LEFT."""
        return self._left_subscription.get_publisher_count() > 0

    def _publish_two_axis(self, released):
        """Estimate and publish the two-axis inclination of each (stamp, set, LEFT) released."""
        msg = self._two_axis_message
        msg.header.frame_id = self._message.header.frame_id
        for _, sample_set, left in released:
            (sec, nanosec), _ = sample_set.front
            estimate = estimate_two_axis_set(self._two_axis, sample_set, left, self._accel_bias)
            msg.header.stamp.sec = sec
            msg.header.stamp.nanosec = nanosec
            TWO_AXIS_INCLINATION_FIELDS.to_message(estimate, msg)
            msg.dea.x, msg.dea.y, msg.dea.z = estimate.dea
            self._two_axis_publisher.publish(msg)
            self._activity.count(('two_axis_status', estimate.status))
            if (estimate.status, estimate.message) != self._last_two_axis:
                self._last_two_axis = (estimate.status, estimate.message)
                text = STATUS_NAMES[estimate.status] + (
                    f': {estimate.message}' if estimate.message else '')
                if self._activity.due(('two_axis_status', estimate.status, estimate.message)):
                    log = (self.get_logger().info if estimate.status == STATUS_OK
                           else self.get_logger().warning)
                    log(f'two-axis status {text}{self._activity.suffix}')

    def _check_mounting(self, sample_set, estimate):
        """Return the estimate, DEGRADED with the reason if the mounting looks wrong."""
        failed = check_mounting(self._monitor, sample_set)
        self._mounting_failed = failed
        if not failed:
            return estimate
        for check in failed:
            self._activity.count(('mounting', check))
        status, message = mounting_status(estimate.status, estimate.message, failed)
        return replace(estimate, status=status, message=message)

    def _log_status_change(self, estimate):
        text = STATUS_NAMES[estimate.status]
        if estimate.message:
            text += f': {estimate.message}'
        if self._activity.due(('status', estimate.status, estimate.message)):
            text += self._activity.suffix
            if estimate.status == STATUS_OK:
                self.get_logger().info(f'status {text}')
            else:
                self.get_logger().warning(f'status {text}')
        self._last_status, self._last_message = estimate.status, estimate.message

    # Calibration ----------------------------------------------------------------------------

    async def _calibrate(self, kind, request, response):
        """Collect calibration_duration s of samples at rest, then store the bias."""
        if self._calibration is not None:
            response.success = False
            response.message = f'a {self._calibration.kind} calibration is already running'
            return response
        duration = self._table.values['calibration_duration']
        self.get_logger().info(f'{kind} calibration: keep the body at rest for {duration} s')
        self._calibration = RestCalibration(kind, duration)
        self._calibration_done = Future()
        timeout = self.create_timer(2.0 * duration + 1.0, lambda: self._finish_calibration(False),
                                    clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            complete = await self._calibration_done
            success, message, result = self._calibration.result(
                complete, self._table.values['rest_gyro_tolerance'],
                self._table.values['rest_accel_tolerance'])
            if success:
                success, message = self._store_calibration(kind, message, result)
        finally:
            self.destroy_timer(timeout)
            self._calibration = None
        response.success = success
        response.message = message
        log = self.get_logger().info if success else self.get_logger().warning
        log(f'{kind} calibration {"done" if success else "refused"}: {message}')
        return response

    def _finish_calibration(self, complete):
        if not self._calibration_done.done():
            self._calibration_done.set_result(complete)

    def _store_calibration(self, kind, message, result):
        """Set the bias parameters from a calibration result; return (success, message)."""
        if kind == 'gyro':
            parameters = [RosParameter('gyro_bias', value=result['gyro_bias'])]
        else:
            common = 0.5 * (np.array(self._table.values['accel_bias_front'])
                            + np.array(self._table.values['accel_bias_rear']))
            half = 0.5 * result['difference']
            front, rear = (common + half).tolist(), (common - half).tolist()
            parameters = [RosParameter('accel_bias_front', value=front),
                          RosParameter('accel_bias_rear', value=rear)]
            message = (f'accel_bias_front = {_format(front)}, accel_bias_rear = {_format(rear)} '
                       f'm/s^2 from {message}')
        outcome = self.set_parameters_atomically(parameters)
        if not outcome.successful:
            return False, f'measured bias not stored: {outcome.reason}'
        return True, message

    # Diagnostics ----------------------------------------------------------------------------

    def _report(self):
        now = time.monotonic()
        self._clock_ns = self.get_clock().now().nanoseconds
        drops = self._drops()
        counts = self._activity.counts
        counts['dropped'] = sum(drops.values())
        period = self._activity.new_period()
        values = {'mode': self._table.values['mode'],
                  'centripetal_source': self._table.values['centripetal_source'],
                  'status': STATUS_NAMES.get(self._last_status, 'none yet'),
                  'status_message': self._last_message,
                  'inclination rate (Hz)': f"{period.rate('published'):.1f}",
                  'sets published': counts['published']}
        for status, name in STATUS_NAMES.items():
            values[f'sets {name}'] = counts['status', status]
        values['sets without gyro'] = self._sync.emitted_without_gyro
        values['clock restarts'] = self._restart.restarts
        values['actuation'] = self._actuation
        values['efforts received'] = counts['efforts_received']
        for reason in (REJECT_MODE, REJECT_NON_FINITE):
            values[f'efforts rejected {reason}'] = counts['effort_rejected', reason]
        values['effort waits timed out'] = counts['effort_waits_timed_out']
        if self._ages_ns:
            ages = np.percentile(self._ages_ns, (50, 99, 100)) * 1e-6
            for name, age in zip(('p50', 'p99', 'max'), ages):
                values[f'latency {name} (ms)'] = f'{age:.2f}'
            self._ages_ns = []
        silent = []
        for source in SOURCES:
            topic = TOPICS[source]
            values[f'{topic} rate (Hz)'] = f"{period.rate(('received', source)):.1f}"
            age = now - self._last_arrival.get(source, self._started)
            if age > SILENT_AFTER:
                silent.append((source, age))
            for reason in DROP_REASONS:
                values[f'{topic} dropped {reason}'] = drops[source, reason]
            for reason in REJECT_REASONS:
                values[f'{topic} rejected {reason}'] = counts['rejected', source, reason]
            for reason in FLAG_REASONS:
                values[f'{topic} flagged {reason}'] = counts['flagged', source, reason]
        if self._axes == 2:
            self._report_two_axis(values, period, now, drops)
        values['calibration'] = ('idle' if self._calibration is None
                                 else f'{self._calibration.kind} running')
        values['mounting'] = (self._monitor.details if self._mounting_failed
                              else 'consistent')
        for check in CHECKS:
            values[f'mounting {check} failed (sets)'] = counts['mounting', check]
        level, message = self._summary(
            silent, period.changes['dropped'] + period.changes['problems'])
        return level, message, values

    def _report_two_axis(self, values, period, now, drops):
        """Add the two-axis values (axes 2) to the diagnostics."""
        status, message = self._last_two_axis
        counts = self._activity.counts
        values['two-axis status'] = STATUS_NAMES.get(status, 'none yet')
        values['two-axis status_message'] = message
        for code, name in STATUS_NAMES.items():
            values[f'two-axis sets {name}'] = counts['two_axis_status', code]
        values['two-axis sets without LEFT'] = self._left_matcher.released_without_left
        topic = INPUT_TOPICS[LEFT]
        values[f'{topic} rate (Hz)'] = f"{period.rate(('received', LEFT)):.1f}"
        values[f'{topic} publishers'] = self._left_subscription.get_publisher_count()
        for reason in LEFT_DROP_REASONS:
            values[f'{topic} dropped {reason}'] = self._left_matcher.drops[reason]
        for reason in REJECT_REASONS:
            values[f'{topic} rejected {reason}'] = counts['rejected', LEFT, reason]
        for reason in FLAG_REASONS:
            values[f'{topic} flagged {reason}'] = counts['flagged', LEFT, reason]

    def _summary(self, silent, new_problems):
        """Return the diagnostic level and message: the most severe condition first."""
        accel_silent = [(s, age) for s, age in silent if s != 'gyro']
        two_axis_status, two_axis_message = self._last_two_axis
        if accel_silent:
            return DiagnosticStatus.ERROR, '; '.join(
                f'no data on {TOPICS[s]} for {age:.1f} s' for s, age in accel_silent)
        if self._last_status == STATUS_INVALID:
            return DiagnosticStatus.ERROR, f'INVALID: {self._last_message}'
        if two_axis_status == STATUS_INVALID:
            return DiagnosticStatus.ERROR, f'two-axis INVALID: {two_axis_message}'
        if silent:
            return DiagnosticStatus.WARN, f'no data on gyro for {silent[0][1]:.1f} s'
        if self._last_status == STATUS_DEGRADED:
            return DiagnosticStatus.WARN, f'DEGRADED: {self._last_message}'
        if two_axis_status == STATUS_DEGRADED:
            return DiagnosticStatus.WARN, f'two-axis DEGRADED: {two_axis_message}'
        if new_problems:
            return DiagnosticStatus.WARN, (f'{new_problems} input samples dropped or rejected '
                                           'in the last period')
        if self._last_status is None:
            return DiagnosticStatus.WARN, 'waiting for synchronized input'
        return DiagnosticStatus.OK, 'ok'


def _format(values):
    return '[' + ', '.join(f'{v:.6g}' for v in values) + ']'


def main(args=None):
    """Run the vdi_estimator node until Ctrl-C or SIGTERM; exit 2 on a bad parameter."""
    return run_node(EstimatorNode, args)
