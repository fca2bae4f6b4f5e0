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
the status is not affected. Only angular_velocity.y of the gyro is used.

Synchronization is `sync.StampSynchronizer` (`sync_tolerance`, `gyro_timeout`, and `max_future`
as its tolerance of a stamp ahead of the other inputs): duplicate, out-of-order, future,
unmatched and overflowing samples are dropped and counted per reason. When both
accelerometers jump back by more than `max_future` (a restarted simulator, a looped bag), the
synchronizer and the estimator start afresh.

Output: one vdi_msgs/Inclination per synchronized set, stamped with the front stamp, frame
`body_frame_id`; status and message come from the estimator (estimate.py): INVALID for
non-finite readings, invalid variances, g_tilde < min_g_tilde; DEGRADED for a stale gyro (no gyro
sample within gyro_timeout: theta_dot from the accelerometers) and out-of-plane motion. Geometry
faults are parameter errors: rejected at start-up (exit 2) and at run time. An accelerometer that
is silent gives no sets, hence no inclination; /diagnostics says which.

/diagnostics (1 Hz): input and output rates, sets per status, drops, rejections and flags per
topic and reason, the current status, and the latency from sample stamp to publication (node
clock; p50, p99, max of the last period; meaningful when the inputs are stamped with the node's
clock). ERROR while an accelerometer has been silent for SILENT_AFTER s or the last set was
INVALID; WARN while the gyro is silent, the last set was DEGRADED or samples were dropped or
rejected in the last period.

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

from collections import Counter
from functools import partial
import math
import struct
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger
from vdi_common.diagnostics import DiagnosticsPublisher
from vdi_common.log_throttle import LogThrottle
from vdi_common.node_main import run_node
from vdi_common.parameters import Parameter, ParameterTable
from vdi_estimator import ESTIMATOR_MODES, make_estimator
from vdi_estimator.closed_form import CENTRIPETAL_SOURCES
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from vdi_estimator.sync import DROP_REASONS, SOURCES, StampSynchronizer
from vdi_msgs.msg import Inclination

TOPICS = {'front': 'imu/front', 'rear': 'imu/rear', 'gyro': 'gyro'}
STATUS_NAMES = {STATUS_OK: 'OK', STATUS_DEGRADED: 'DEGRADED', STATUS_INVALID: 'INVALID'}
REJECT_REASONS = ('wrong_frame_id', 'future_stamp', 'malformed')
FLAG_REASONS = ('nonfinite_value', 'bad_covariance', 'unknown_covariance')
# A serialized sensor_msgs/Imu ends in 37 float64: orientation (4), its covariance (9),
# angular_velocity (3), its covariance (9), linear_acceleration (3), its covariance (9).
ANGULAR_VELOCITY, ANGULAR_VELOCITY_COVARIANCE = 13, 16
LINEAR_ACCELERATION, LINEAR_ACCELERATION_COVARIANCE = 25, 28
CDR_LE = b'\x00\x01'
_CDR_HEADER = struct.Struct('<iII')   # stamp sec, nanosec, frame_id length with its NUL
_CDR_VALUES = struct.Struct('<37d')
SILENT_AFTER = 1.0        # s of wall time without a message: the input is silent
LOG_PERIOD = 5.0          # s between two logs of the same kind
REST_NOISE_SIGMAS = 3.0   # at rest a channel's std stays within this many reported sigmas
MIN_CALIBRATION_SAMPLES = 10

PARAMETERS = [
    Parameter('sensor_distance', 2.0, 'l, m: base O to the sensor point P along the body',
              low=1e-3, high=100.0),
    Parameter('sensor_baseline', 0.25, 'd, m: front to rear accelerometer across the body',
              low=1e-3, high=100.0),
    Parameter('gravity', 9.81, 'm/s^2', low=0.1, high=100.0),
    Parameter('mode', 'closed_form', 'estimator: closed form (paper) or fused',
              choices=ESTIMATOR_MODES),
    Parameter('centripetal_source', 'accelerometers',
              'where the centripetal term l omega^2 of g_tilde cos(theta) comes from',
              choices=CENTRIPETAL_SOURCES),
    Parameter('sync_tolerance', 0.0004, 's: front/rear/gyro stamps that belong to one sample',
              low=1e-9, high=1.0),
    Parameter('gyro_timeout', 0.1, 's of sample time without a gyro sample: gyro stale, DEGRADED',
              low=1e-3, high=60.0),
    Parameter('min_g_tilde', 2.0, 'm/s^2: below, free fall, INVALID', low=1e-3, high=100.0),
    Parameter('calibration_duration', 2.0, 's of samples averaged by the calibration services',
              low=0.01, high=600.0),
    Parameter('max_future', 1.0,
              's: a stamp further ahead of the node clock, or of the other inputs, is rejected; '
              'a jump back further on both accelerometers restarts the synchronizer',
              low=1e-3, high=3600.0),
    Parameter('gyro_bias', 0.0, 'rad/s, subtracted from the pitch rate (calibrate_gyro)',
              low=-1.0, high=1.0),
    Parameter('accel_bias_front', [0.0, 0.0, 0.0],
              'm/s^2 [x, y, z], subtracted from imu/front (calibrate_accelerometers)',
              low=-5.0, high=5.0, length=3),
    Parameter('accel_bias_rear', [0.0, 0.0, 0.0],
              'm/s^2 [x, y, z], subtracted from imu/rear (calibrate_accelerometers)',
              low=-5.0, high=5.0, length=3),
    Parameter('accel_noise_variance', 1.23e-4,
              '(m/s^2)^2 per axis, used when a message gives no covariance (ADXL213 at 100 Hz)',
              low=0.0, high=1e3),
    Parameter('gyro_noise_variance', 3.43e-6,
              '(rad/s)^2, used when a message gives no covariance (ADXRS450 at 100 Hz)',
              low=0.0, high=1e3),
    Parameter('rest_gyro_tolerance', 0.005,
              'rad/s: gyro std allowed above its noise while calibrating at rest',
              low=0.0, high=10.0),
    Parameter('rest_accel_tolerance', 0.05,
              'm/s^2: accelerometer std allowed above its noise while calibrating at rest',
              low=0.0, high=100.0),
    Parameter('front_frame_id', 'vdi_front', 'frame_id expected on imu/front'),
    Parameter('rear_frame_id', 'vdi_rear', 'frame_id expected on imu/rear'),
    Parameter('gyro_frame_id', 'vdi_gyro', 'frame_id expected on gyro'),
    Parameter('body_frame_id', 'vdi_body', 'frame_id of the inclination'),
    Parameter('queue_depth', 1000,
              'depth of the input subscriptions and the inclination publisher (bursts, stalls)',
              low=1, high=100000, read_only=True),
]
ESTIMATOR_KEYS = ('sensor_distance', 'sensor_baseline', 'gravity', 'mode', 'centripetal_source',
                  'min_g_tilde', 'gyro_bias', 'accel_bias_front', 'accel_bias_rear')
SYNC_KEYS = ('sync_tolerance', 'gyro_timeout', 'max_future')


def build_estimator(values):
    """Return the estimator the parameter values describe (ValueError, ImportError if none)."""
    return make_estimator(
        values['mode'], geometry=(values['sensor_distance'], values['sensor_baseline']),
        gravity=values['gravity'], centripetal_source=values['centripetal_source'],
        min_g_tilde=values['min_g_tilde'], gyro_bias=values['gyro_bias'],
        accel_bias=(values['accel_bias_front'], values['accel_bias_rear']))


def build_synchronizer(values):
    """Return the stamp synchronizer the parameter values describe."""
    return StampSynchronizer(values['sync_tolerance'], values['gyro_timeout'],
                             future_tolerance=values['max_future'])


def check_parameters(values):
    """Return why the estimator cannot run with these values, or None."""
    try:
        build_estimator(values)
        build_synchronizer(values)
    except ImportError as error:
        return f"parameter 'mode': '{values['mode']}' is not available ({error})"
    except ValueError as error:
        return str(error)
    return None


class RestCalibration:
    """The samples of one calibration at rest, and the biases they give (no rclpy)."""

    def __init__(self, kind, duration):
        """Collect for duration s of sample stamps; kind is 'gyro' or 'accelerometers'."""
        self.kind = kind
        self.duration = duration
        self._first = None
        self.span = 0.0
        self.rows = []   # front x, y, z, rear x, y, z, gyro rate (NaN if none)
        self.noise = []  # the reported variances of the same channels

    def add(self, stamp, front, rear, gyro):
        """Add one set (readings, variances); return True once duration s are covered."""
        (front_reading, front_variance), (rear_reading, rear_variance) = front, rear
        rate, rate_variance = gyro if gyro is not None else (math.nan, math.nan)
        row = (*front_reading, *rear_reading, rate)
        if not all(math.isfinite(value) for value in row[:6]):
            return False
        if self._first is None:
            self._first = stamp
        self.rows.append(row)
        self.noise.append((*front_variance, *rear_variance, rate_variance))
        self.span = stamp - self._first
        return self.span >= self.duration

    def result(self, complete, gyro_tolerance, accel_tolerance):
        """Return (success, message, {name: value}); complete: duration s were collected."""
        rows = np.array(self.rows, dtype=float).reshape(-1, 7)
        noise = np.array(self.noise, dtype=float).reshape(-1, 7)
        if self.kind == 'gyro':
            with_gyro = np.isfinite(rows[:, 6])
            rows, noise = rows[with_gyro], noise[with_gyro]
            if len(rows) < MIN_CALIBRATION_SAMPLES:
                return False, (f'no gyro data: {len(rows)} sets with a gyro sample in '
                               f'{self.span:.2f} s of samples'), {}
        elif len(rows) < MIN_CALIBRATION_SAMPLES:
            return False, (f'no data: {len(rows)} synchronized sets in {self.span:.2f} s '
                           '(are both accelerometers publishing?)'), {}
        if not complete:
            return False, (f'timed out with {self.span:.2f} s of the {self.duration} s of '
                           f'samples ({len(rows)} sets)'), {}
        moving = _motion(rows, noise, gyro_tolerance, accel_tolerance)
        if moving:
            return False, f'body moving, calibrate at rest: {moving}', {}
        mean = rows.mean(axis=0)
        if self.kind == 'gyro':
            bias = float(mean[6])
            return True, (f'gyro_bias = {bias:.6g} rad/s from {len(rows)} samples over '
                          f'{self.span:.2f} s'), {'gyro_bias': bias}
        return True, f'{len(rows)} samples over {self.span:.2f} s', {
            'difference': mean[0:3] - mean[3:6]}


def _motion(rows, noise, gyro_tolerance, accel_tolerance):
    """Return which channel moved (std above 3 sigma of its noise plus tolerance), or ''."""
    names = ('front x', 'front y', 'front z', 'rear x', 'rear y', 'rear z', 'gyro')
    for name, column, variances in zip(names, rows.T, noise.T):
        known = np.isfinite(column)
        if known.sum() < 2:
            continue   # no gyro in the sets of an accelerometer calibration
        sigma = math.sqrt(max(float(np.mean(variances[known])), 0.0))
        allowed = REST_NOISE_SIGMAS * sigma + (gyro_tolerance if name == 'gyro'
                                               else accel_tolerance)
        std = float(np.std(column[known]))
        if std > allowed:
            return f'{name} std {std:.4g} > {allowed:.4g} allowed'
    return ''


class EstimatorNode(Node):
    """The vdi_estimator node; see the module docstring."""

    def __init__(self, **node_options):
        """Declare and check the parameters, then create the topics, services and timers."""
        super().__init__('vdi_estimator', namespace='vdi', **node_options)
        self._table = ParameterTable(PARAMETERS, check_parameters)
        values = self._table.declare(self)
        self._estimator = self._sync = self._estimator_args = self._sync_args = None
        self._retired_drops = Counter()
        self._message = Inclination()
        self._apply(values)
        self.add_post_set_parameters_callback(lambda _: self._apply(self._table.values))

        self._received = Counter()
        self._rejected = Counter()
        self._flagged = Counter()
        self._statuses = Counter()
        self._last_arrival = {}
        self._newest = dict.fromkeys(SOURCES, -math.inf)
        self._jumped_back = set()
        self._restarts = 0
        self._published = 0
        self._last_status = None
        self._last_message = ''
        self._throttle = LogThrottle(LOG_PERIOD)
        self._clock_ns = 0
        self._ages_ns = []   # node clock at publish minus sample stamp, this period
        self._calibration = None
        self._calibration_done = None
        self._started = time.monotonic()
        self._previous_report = (self._started, Counter(), 0, 0)  # time, received, sets, drops

        depth = values['queue_depth']
        self._publisher = self.create_publisher(Inclination, 'inclination', depth)
        input_qos = QoSProfile(depth=depth, reliability=qos_profile_sensor_data.reliability,
                               durability=qos_profile_sensor_data.durability,
                               history=qos_profile_sensor_data.history)
        # No QoS event handlers on the inputs: a best-effort volatile reader matches any writer,
        # and each handler costs the executor about 15 us per wait, at 1 kHz several per sample.
        self._subscriptions_by_source = {
            source: self.create_subscription(
                Imu, TOPICS[source],
                partial(self._on_gyro if source == 'gyro' else self._on_accel, source),
                input_qos, raw=True,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            for source in SOURCES}
        services = ReentrantCallbackGroup()
        self._calibration_services = [
            self.create_service(Trigger, 'estimator/calibrate_gyro',
                                partial(self._calibrate, 'gyro'), callback_group=services),
            self.create_service(Trigger, 'estimator/calibrate_accelerometers',
                                partial(self._calibrate, 'accelerometers'),
                                callback_group=services)]
        self._diagnostics = DiagnosticsPublisher(self, self._report)
        self.get_logger().info(
            f"mode {values['mode']}, l = {values['sensor_distance']} m, "
            f"d = {values['sensor_baseline']} m; inputs "
            + ', '.join(self.resolve_topic_name(topic) for topic in TOPICS.values()))

    # Parameters -----------------------------------------------------------------------------

    def _apply(self, values):
        """Take over the parameter values; rebuild the estimator and synchronizer if needed."""
        self._frame_ids = {source: values[f'{source}_frame_id'] for source in SOURCES}
        self._accel_default = (values['accel_noise_variance'],) * 3
        self._gyro_default = values['gyro_noise_variance']
        self._max_future_ns = int(values['max_future'] * 1e9)
        self._max_future = values['max_future']
        estimator_args = {key: values[key] for key in ESTIMATOR_KEYS}
        if estimator_args != self._estimator_args:
            self._estimator = build_estimator(values)
            self._estimator_args = estimator_args
        sync_args = {key: values[key] for key in SYNC_KEYS}
        if sync_args != self._sync_args:
            self._retire_synchronizer()
            self._sync = build_synchronizer(values)
            self._sync_args = sync_args
        self._message.header.frame_id = values['body_frame_id']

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
        sample = self._accept(source, data)
        if sample is None:
            return
        stamp, values = sample
        reading = values[LINEAR_ACCELERATION:LINEAR_ACCELERATION + 3]
        if not math.isfinite(reading[0] + reading[1] + reading[2]):
            self._flag(source, 'nonfinite_value', f'non-finite acceleration {reading}')
        variance = values[LINEAR_ACCELERATION_COVARIANCE:LINEAR_ACCELERATION_COVARIANCE + 9:4]
        if _unknown(variance):
            self._flagged[source, 'unknown_covariance'] += 1
            variance = self._accel_default
        elif not (min(variance) >= 0.0 and math.isfinite(sum(variance))):
            self._flag(source, 'bad_covariance', f'invalid covariance diagonal {variance}')
        self._push(source, stamp, (reading, variance))

    def _on_gyro(self, source, data):
        sample = self._accept(source, data)
        if sample is None:
            return
        stamp, values = sample
        rate = values[ANGULAR_VELOCITY + 1]
        if not math.isfinite(rate):
            self._flag(source, 'nonfinite_value', f'non-finite pitch rate {rate}')
        diagonal = values[ANGULAR_VELOCITY_COVARIANCE:ANGULAR_VELOCITY_COVARIANCE + 9:4]
        variance = diagonal[1]
        if _unknown(diagonal):
            self._flagged[source, 'unknown_covariance'] += 1
            variance = self._gyro_default
        elif not (variance >= 0.0 and math.isfinite(variance)):
            self._flag(source, 'bad_covariance', f'invalid pitch rate variance {variance}')
        self._push(source, stamp, (rate, variance))

    def _accept(self, source, data):
        """Return ((sec, nanosec), values) of a serialized Imu if it is acceptable, else None."""
        self._received[source] += 1
        self._last_arrival[source] = time.monotonic()
        try:
            sec, nanosec, frame_id, values = read_imu(data)
        except ValueError as error:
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
        self._rejected[source, reason] += 1
        if self._throttle.due((source, reason)):
            self.get_logger().warning(
                f'{TOPICS[source]}: rejected, {detail}{self._throttle.suffix}')

    def _flag(self, source, reason, detail):
        self._flagged[source, reason] += 1
        if self._throttle.due((source, reason)):
            self.get_logger().warning(
                f'{TOPICS[source]}: {detail}, the set is INVALID{self._throttle.suffix}')

    def _push(self, source, stamp, data):
        t = stamp[0] + stamp[1] * 1e-9
        self._detect_restart(source, t)
        for sample_set in self._sync.push(source, t, (stamp, data)):
            self._publish(sample_set)

    def _detect_restart(self, source, t):
        """Start afresh once both accelerometers jumped back by more than max_future."""
        if t >= self._newest[source] - self._max_future:
            self._newest[source] = max(self._newest[source], t)
            self._jumped_back.discard(source)
            return
        self._jumped_back.add(source)
        if source != 'gyro' and {'front', 'rear'} <= self._jumped_back:
            self.get_logger().warning(
                f'sample stamps jumped back to {t:.3f} s: restarting the synchronizer and '
                'the estimator')
            self._sync.reset()
            self._estimator.reset()
            self._newest = dict.fromkeys(SOURCES, -math.inf)
            self._newest[source] = t
            self._jumped_back.clear()
            self._restarts += 1

    # Output ---------------------------------------------------------------------------------

    def _publish(self, sample_set):
        (sec, nanosec), (front, front_variance) = sample_set.front
        rear, rear_variance = sample_set.rear[1]
        if sample_set.gyro_valid:
            rate, rate_variance = sample_set.gyro[1]
        else:
            rate = rate_variance = None
        # Equal variances everywhere (the usual case) take the estimator's scalar fast path.
        if front_variance == rear_variance and front_variance.count(front_variance[0]) == 3:
            accel_variance = front_variance[0]
        else:
            accel_variance = (front_variance, rear_variance)
        estimate = self._estimator.update(sample_set.stamp, front, rear, rate, accel_variance,
                                          rate_variance, sample_set.gyro_valid)
        msg = self._message
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = nanosec
        msg.status = estimate.status
        msg.status_message = estimate.message
        msg.theta = estimate.theta
        msg.theta_dot = estimate.theta_dot
        msg.theta_ddot = estimate.theta_ddot
        msg.g_tilde = estimate.g_tilde
        msg.phi = estimate.phi
        msg.beta = estimate.beta
        msg.theta_variance = estimate.theta_variance
        msg.theta_dot_variance = estimate.theta_dot_variance
        msg.g_tilde_variance = estimate.g_tilde_variance
        self._publisher.publish(msg)
        self._ages_ns.append(self.get_clock().now().nanoseconds - sec * 1_000_000_000 - nanosec)
        self._published += 1
        self._statuses[estimate.status] += 1
        if estimate.status != self._last_status or estimate.message != self._last_message:
            self._log_status_change(estimate)
        if self._calibration is not None and self._calibration.add(
                sample_set.stamp, sample_set.front[1], sample_set.rear[1],
                sample_set.gyro[1] if sample_set.gyro_valid else None):
            self._finish_calibration(True)

    def _log_status_change(self, estimate):
        text = STATUS_NAMES[estimate.status]
        if estimate.message:
            text += f': {estimate.message}'
        if self._throttle.due(('status', estimate.status, estimate.message)):
            text += self._throttle.suffix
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
        previous_time, previous_received, previous_published, previous_problems = \
            self._previous_report
        period = max(now - previous_time, 1e-9)
        drops = self._drops()
        problems = sum(drops.values()) + sum(self._rejected.values())
        self._previous_report = (now, Counter(self._received), self._published, problems)

        values = {'mode': self._table.values['mode'],
                  'centripetal_source': self._table.values['centripetal_source'],
                  'status': STATUS_NAMES.get(self._last_status, 'none yet'),
                  'status_message': self._last_message,
                  'inclination rate (Hz)': _rate(self._published - previous_published, period),
                  'sets published': self._published}
        for status, name in STATUS_NAMES.items():
            values[f'sets {name}'] = self._statuses[status]
        values['sets without gyro'] = self._sync.emitted_without_gyro
        values['clock restarts'] = self._restarts
        if self._ages_ns:
            ages = np.percentile(self._ages_ns, (50, 99, 100)) * 1e-6
            for name, age in zip(('p50', 'p99', 'max'), ages):
                values[f'latency {name} (ms)'] = f'{age:.2f}'
            self._ages_ns = []
        silent = []
        for source in SOURCES:
            topic = TOPICS[source]
            values[f'{topic} rate (Hz)'] = _rate(
                self._received[source] - previous_received[source], period)
            age = now - self._last_arrival.get(source, self._started)
            if age > SILENT_AFTER:
                silent.append((source, age))
            for reason in DROP_REASONS:
                values[f'{topic} dropped {reason}'] = drops[source, reason]
            for reason in REJECT_REASONS:
                values[f'{topic} rejected {reason}'] = self._rejected[source, reason]
            for reason in FLAG_REASONS:
                values[f'{topic} flagged {reason}'] = self._flagged[source, reason]
        values['calibration'] = ('idle' if self._calibration is None
                                 else f'{self._calibration.kind} running')
        level, message = self._summary(silent, problems - previous_problems)
        return level, message, values

    def _summary(self, silent, new_problems):
        """Return the diagnostic level and message: the most severe condition first."""
        accel_silent = [(s, age) for s, age in silent if s != 'gyro']
        if accel_silent:
            return DiagnosticStatus.ERROR, '; '.join(
                f'no data on {TOPICS[s]} for {age:.1f} s' for s, age in accel_silent)
        if self._last_status == STATUS_INVALID:
            return DiagnosticStatus.ERROR, f'INVALID: {self._last_message}'
        if silent:
            return DiagnosticStatus.WARN, f'no data on gyro for {silent[0][1]:.1f} s'
        if self._last_status == STATUS_DEGRADED:
            return DiagnosticStatus.WARN, f'DEGRADED: {self._last_message}'
        if new_problems:
            return DiagnosticStatus.WARN, (f'{new_problems} input samples dropped or rejected '
                                           'in the last period')
        if self._last_status is None:
            return DiagnosticStatus.WARN, 'waiting for synchronized input'
        return DiagnosticStatus.OK, 'ok'


def read_imu(data):
    """
    Return (sec, nanosec, frame_id, values) of a serialized sensor_msgs/Imu.

    values are its 37 float64 fields in message order (see ANGULAR_VELOCITY etc.).
    Plain CDR little endian, what rmw_fastrtps sends, is read in place: taking the Python message
    costs about 18 us, three times a sample. Other encodings go through rclpy. Raise ValueError
    if data is not an Imu.
    """
    if data[:2] == CDR_LE:
        try:
            sec, nanosec, length = _CDR_HEADER.unpack_from(data, 4)
            frame_id = data[16:15 + length].decode('utf-8', 'replace')
            # Offsets count from the end of the 4-byte encapsulation; float64 are 8-aligned.
            values = _CDR_VALUES.unpack_from(data, 4 + ((12 + length + 7) & ~7))
        except struct.error as error:
            raise ValueError(f'malformed Imu ({len(data)} bytes): {error}') from None
        return sec, nanosec, frame_id, values
    try:
        msg = deserialize_message(data, Imu)
    except Exception as error:   # rclpy raises several kinds, none of them documented
        raise ValueError(f'malformed Imu ({len(data)} bytes): {error}') from None
    values = (*_vector(msg.orientation, 'xyzw'), *msg.orientation_covariance,
              *_vector(msg.angular_velocity, 'xyz'), *msg.angular_velocity_covariance,
              *_vector(msg.linear_acceleration, 'xyz'), *msg.linear_acceleration_covariance)
    stamp = msg.header.stamp
    return stamp.sec, stamp.nanosec, msg.header.frame_id, tuple(float(v) for v in values)


def _vector(msg, axes):
    return (getattr(msg, axis) for axis in axes)


def _unknown(diagonal):
    """Return whether a covariance diagonal means 'unknown' (REP-145: [0] = -1, or all zero)."""
    return diagonal[0] == -1.0 or diagonal == (0.0, 0.0, 0.0)


def _rate(count, period):
    return f'{count / period:.1f}'


def _format(values):
    return '[' + ', '.join(f'{v:.6g}' for v in values) + ']'


def main(args=None):
    """Run the vdi_estimator node until Ctrl-C or SIGTERM; exit 2 on a bad parameter."""
    return run_node(EstimatorNode, args)
