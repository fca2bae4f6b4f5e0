"""
ROS 2 node vdi_sim: the simulated pendulum, its VDI sensors and ground truth (ros-api.md).

Publishes ``imu/front``, ``imu/rear`` (sensor_msgs/Imu, specific force in the sensor frame),
``gyro`` (sensor_msgs/Imu, body rate in the sensor frame: the pitch rate in angular_velocity.y
while gyro_rotation is zero), ``truth`` (vdi_msgs/PendulumState),
``/clock`` when publish_clock is true, and ``/diagnostics``; subscribes ``effort``
(vdi_msgs/EffortCommand); serves ``sim/reset`` (vdi_msgs/srv/ResetSim). All physics is in the
pure modules plant, profiles and sensors; this module only schedules, converts and validates.

Sampling (docs/architecture.md): sample k is taken at t_k = k / rate_hz from the state at t_k
with the effort held over the previous interval (u_{k-1}); the effort then held over
[t_k, t_{k+1}) is the latest accepted command, integrated with `substeps` RK4 steps. The four
sensor and truth messages of one sample carry the same stamp; /clock is published first.

Stamps: with publish_clock true, stamps are the sim time from 0 and /clock carries it (run the
other nodes with use_sim_time). Otherwise stamps are the wall (system) time at which sample 0
was published plus the sim time, so now - stamp is the latency at real_time_factor 1. A reset
restarts the plant (its state, time and base profile) but not the stamps, which stay monotonic.

Timing:

- real_time_factor > 0 paces the samples at rate_hz * real_time_factor on the wall clock
  (`timing.PacedSchedule`). After a stall the sim catches up in bursts of up to
  CATCH_UP_SAMPLES samples; more than MAX_LAG_S behind, the schedule restarts from now (counted
  as an overrun; stamps then lag the wall clock).
- real_time_factor = 0 runs as fast as the executor allows.
- lockstep: after publishing sample k the sim waits, up to lockstep_timeout of wall time, for the
  effort stamped t_k, then steps at once (or when the paced time has come). On a timeout it warns
  and steps with the held effort. In lockstep, sample 0 waits until ``effort`` has a publisher
  and every subscriber of the sample topics in the graph is matched (polled every
  lockstep_timeout), so that a loop or a recorder started at the same time does not lose the
  first samples to discovery.

Effort: zero-order hold of the latest accepted command (`timing.EffortHold`). Rejected
(counted, logged, throttled): a mode other than the actuation, a non-finite effort, a stamp
further than effort_timeout from the latest sample (another clock?). Commands answering samples
from before the latest reset are ignored. A held command older than effort_timeout (sim time,
from its stamp to the current sample) drops to zero with a warning.

Fallen: once |beta| >= fall_angle the plant stops integrating; the node keeps publishing the
readings and truth (fallen = true) and logs it once per fall; sim/reset restarts it.

Mounting: front_rotation, rear_rotation and gyro_rotation place the sensor frames vdi_front,
vdi_rear, vdi_gyro in vdi_body (vdi_common.mounting); each reading is published as
R^T (v_body + noise), so a rotated run shares the noise realization of the unrotated one
(sensors.SensorSimulator). The covariances are sigma^2 I, the same in every frame.

Backend mujoco (vdi-model.md section 9; MuJoCo is imported only then): the plant is
mujoco_plant.MujocoPlant (model_file, or the packaged MJCF with the plant and geometry
parameters written into it), the readings are MuJoCo's accelerometers and gyro plus the
datasheet noise (sensors.TwoAxisSensorNoise), rotated by front_rotation, rear_rotation,
left_rotation and gyro_rotation. It also publishes ``imu/left`` (frame vdi_left) and
``two_axis_truth`` (vdi_msgs/TwoAxisInclination: the true DEA, roll, pitch, their rates and
g_tilde, status OK, covariance 0), takes ``two_axis_effort`` (vdi_msgs/TwoAxisEffort, torques
about x_b and y_b), and publishes ``truth`` in the pitch plane (TwoAxisTruth.planar: beta is the
pitch hinge, theta the DEA pitch). A command on ``effort`` (torque mode) is a pitch torque with
roll torque 0; the latest accepted command of either topic is held, and either answers a
lockstep sample. sim/reset restarts pitch at (beta, omega), roll at 0, rate 0. A model_file
keeps its own body and sites: the node warns when their geometry differs from
sensor_distance, sensor_baseline, left_offset (which the estimator uses).

Parameters: real_time_factor, lockstep, lockstep_timeout, effort_timeout and paused
(DYNAMIC_PARAMETERS) can be set at run time; every other parameter is read-only (structural,
fixed at start-up).
"""

import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu
from vdi_common.activity import Activity
from vdi_common.actuation import mode_code
from vdi_common.diagnostics import DiagnosticsPublisher, ERROR, OK, WARN
from vdi_common.messages import FieldMap
from vdi_common.node_main import run_node
from vdi_common.parameters import ParameterTable
from vdi_common.qos import quiet_publisher, quiet_subscription
from vdi_common.schema import ParameterError
from vdi_common.stamps import NANOSECONDS, set_nanoseconds, to_nanoseconds
from vdi_msgs.msg import EffortCommand, PendulumState, TwoAxisEffort, TwoAxisInclination
from vdi_msgs.srv import ResetSim
from vdi_sim.parameters import build_plant, build_sensors, DYNAMIC_PARAMETERS, SIM_SCHEMA
from vdi_sim.plant import PlantTruth
from vdi_sim.timing import CATCH_UP_SAMPLES, EffortHold, PacedSchedule
from vdi_sim.timing import REJECT_MODE, REJECT_NON_FINITE, REJECT_STAMP

LOG_PERIOD = 2.0   # s between two logs of the same kind
COUNTERS = ('efforts_received', 'two_axis_efforts_received', 'efforts_rejected_mode',
            'efforts_rejected_non_finite', 'efforts_rejected_stamp', 'effort_timeouts',
            'lockstep_timeouts', 'overruns', 'integration_errors')
# A rise of any of these since the last report makes /diagnostics WARN.
PROBLEMS = COUNTERS[2:]
# PlantTruth -> vdi_msgs/PendulumState: every field but t (the stamp carries it).
TRUTH_FIELDS = FieldMap(PlantTruth, skip=('t',))
TWO_AXIS_TRUTH_FIELDS = ('roll', 'pitch', 'roll_rate', 'pitch_rate', 'g_tilde')
GEOMETRY_TOLERANCE = 1e-9   # m: a model_file's sites against the geometry parameters


def effort_text(effort):
    """Return an effort (a number, or the 3-D plant's (roll, pitch)) for a log line."""
    if isinstance(effort, tuple):
        return f'(roll {effort[0]:g}, pitch {effort[1]:g}) N m'
    return f'{effort:g}'


def imu_message(frame_id, accel_variance=None, gyro_variance=None):
    """Return an Imu message for frame_id; a variance of None marks that quantity absent."""
    msg = Imu()
    msg.header.frame_id = frame_id
    msg.orientation_covariance[0] = -1.0
    for field, variance in (('linear_acceleration_covariance', accel_variance),
                            ('angular_velocity_covariance', gyro_variance)):
        covariance = getattr(msg, field)
        if variance is None:
            covariance[0] = -1.0
        else:
            covariance[0::4] = variance
    return msg


class SimNode(Node):
    """The vdi_sim node; see the module docstring."""

    def __init__(self, **node_options):
        """Declare and check the parameters, build the plant and sensors, start publishing."""
        super().__init__('vdi_sim', namespace='vdi', **node_options)
        self._table = ParameterTable(SIM_SCHEMA)
        values = self._table.declare(self)
        self._two_axis = values['backend'] == 'mujoco'
        try:
            self._plant = build_plant(values)
            self._sensors = build_sensors(values)
        except ValueError as error:
            raise ParameterError(str(error)) from error
        if self._two_axis and values['model_file']:
            self._check_model_geometry(values)
        self._rate_hz = values['rate_hz']
        self._dt = 1.0 / self._rate_hz
        self._substeps = values['substeps']
        self._actuation = values['actuation']
        self._mode = mode_code(self._actuation)
        self._publish_clock = values['publish_clock']
        self._start_when_matched = values['start_when_matched']
        self._init_state()
        self._init_messages()
        self._init_ros()
        self._configure_timing()
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.get_logger().info(
            f"backend {values['backend']}, {self._actuation} actuation at "
            f'{self._rate_hz:g} Hz, {self._substeps} RK4 substeps, real_time_factor '
            f'{self._rtf:g}, lockstep {self._lockstep}; stamps: '
            + ('sim time from 0 on /clock' if self._publish_clock
               else 'wall time at start + sim time'))

    def _check_model_geometry(self, values):
        """Warn where a model_file's sites differ from the geometry parameters."""
        geometry, left_offset = self._plant.geometry
        model = {'sensor_distance': geometry.sensor_distance,
                 'sensor_baseline': geometry.sensor_baseline, 'left_offset': left_offset}
        for name, value in model.items():
            if abs(value - values[name]) > GEOMETRY_TOLERANCE:
                self.get_logger().warning(
                    f"model_file {values['model_file']}: its sites give {name} = {value:g} m, "
                    f'the parameter is {values[name]:g} m; the estimator must be given '
                    f'{value:g}')

    def _init_state(self):
        self._k = -1                  # index of the latest published sample
        self._started = False
        self._paused = False
        self._stamp_ns = None         # stamp of the latest published sample
        self._epoch_ns = 0
        self._state_published = False  # the plant state is already out: step before the next
        self._zero = (0.0, 0.0) if self._two_axis else 0.0
        self._applied = self._zero    # effort held over the interval before the current state
        self._hold = EffortHold(self._mode, timeout_ns=0, zero=self._zero)
        self._waiting = False         # lockstep: the latest sample awaits its effort
        # start_when_matched: the body is held in its initial state until the first effort.
        self._released = not self._start_when_matched
        self._published_at = 0.0      # wall (monotonic) time of the latest sample
        self._schedule = None         # PacedSchedule while real_time_factor > 0
        self._rtf = None
        self._fall_logged = False
        self._activity = Activity(self.get_logger(), LOG_PERIOD)
        self._samples_reported = 0

    def _init_messages(self):
        accel_variance = self._sensors.accel_sigma ** 2
        gyro_variance = self._sensors.gyro_sigma ** 2
        self._front_msg = imu_message('vdi_front', accel_variance=accel_variance)
        self._rear_msg = imu_message('vdi_rear', accel_variance=accel_variance)
        self._gyro_msg = imu_message('vdi_gyro', gyro_variance=gyro_variance)
        self._truth_msg = PendulumState(mode=self._mode)
        self._truth_msg.header.frame_id = 'world'
        self._left_msg = imu_message('vdi_left', accel_variance=accel_variance)
        self._two_axis_truth_msg = TwoAxisInclination(status=TwoAxisInclination.STATUS_OK)
        self._two_axis_truth_msg.header.frame_id = 'vdi_body'
        self._clock_msg = ClockMsg()
        # One stamp object shared by every message of a sample: set once, published with each.
        self._stamp = self._truth_msg.header.stamp
        for msg in (self._front_msg, self._rear_msg, self._gyro_msg, self._left_msg,
                    self._two_axis_truth_msg):
            msg.header.stamp = self._stamp
        self._clock_msg.clock = self._stamp

    def _init_ros(self):
        self._front_pub = self.create_publisher(Imu, 'imu/front', 10,
                                                event_callbacks=quiet_publisher())
        self._rear_pub = self.create_publisher(Imu, 'imu/rear', 10,
                                               event_callbacks=quiet_publisher())
        self._gyro_pub = self.create_publisher(Imu, 'gyro', 10, event_callbacks=quiet_publisher())
        self._truth_pub = self.create_publisher(PendulumState, 'truth', 10,
                                                event_callbacks=quiet_publisher())
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', 10,
                                                 event_callbacks=quiet_publisher())
                           if self._publish_clock else None)
        self._sample_publishers = (self._front_pub, self._rear_pub, self._gyro_pub,
                                   self._truth_pub)
        self._effort_subs = [self.create_subscription(
            EffortCommand, 'effort', self._on_effort, 10,
            event_callbacks=quiet_subscription(matched=self._on_effort_matched))]
        if self._two_axis:
            self._left_pub = self.create_publisher(Imu, 'imu/left', 10,
                                                   event_callbacks=quiet_publisher())
            self._two_axis_truth_pub = self.create_publisher(
                TwoAxisInclination, 'two_axis_truth', 10, event_callbacks=quiet_publisher())
            # The sensor topics first: the start gate asks the first three for a reader.
            self._sample_publishers = (self._front_pub, self._rear_pub, self._gyro_pub,
                                       self._left_pub, self._truth_pub,
                                       self._two_axis_truth_pub)
            self._effort_subs.append(self.create_subscription(
                TwoAxisEffort, 'two_axis_effort', self._on_two_axis_effort, 10,
                event_callbacks=quiet_subscription(matched=self._on_effort_matched)))
        self.create_service(ResetSim, 'sim/reset', self._on_reset)
        # Steady clock: the sim is the time source, it never runs on /clock itself.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tick = self.create_timer(self._dt, self._on_tick, clock=steady, autostart=False)
        self._watchdog = self.create_timer(1.0, self._on_watchdog, clock=steady,
                                           autostart=False)
        self._free_run = self.create_guard_condition(self._try_advance)
        self._diagnostics = DiagnosticsPublisher(self, self._report)

    # Scheduling ---------------------------------------------------------------------------

    def _configure_timing(self):
        """Apply the run-time parameters; restart the pacing if real_time_factor changed."""
        values = self._table.values
        if self._paused and not values['paused'] and self._schedule is not None:
            self._schedule.restart(time.monotonic())   # resume the paced schedule from now
        self._paused = values['paused']
        self._lockstep = values['lockstep']
        self._lockstep_timeout = values['lockstep_timeout']
        self._hold.timeout_ns = round(values['effort_timeout'] * NANOSECONDS)
        if values['real_time_factor'] != self._rtf:
            self._rtf = values['real_time_factor']
            if self._rtf > 0.0:
                self._schedule = PacedSchedule(self._dt / self._rtf)
                self._tick.timer_period_ns = round(self._schedule.period * NANOSECONDS)
                self._tick.reset()
                self._schedule.restart(time.monotonic())
            else:
                self._schedule = None
                self._tick.cancel()
        self._watchdog.timer_period_ns = round(self._lockstep_timeout * NANOSECONDS)
        if self._lockstep:
            self._watchdog.reset()
        else:
            self._watchdog.cancel()
            self._waiting = False
        self._try_advance()

    def _on_parameters_set(self, parameters):
        if any(parameter.name in DYNAMIC_PARAMETERS for parameter in parameters):
            self._configure_timing()

    def _on_effort_matched(self, status):
        if status.current_count > 0:
            self._try_advance()

    def _try_advance(self):
        """Publish the next sample if nothing holds it back (lockstep, pacing, start gate)."""
        if self._waiting or self._paused:
            return
        if not self._started and (self._lockstep or self._start_when_matched) and \
                not self._ready_to_start():
            return
        if self._schedule is None:
            self._advance()
            if not self._lockstep:
                self._free_run.trigger()
            return
        now = time.monotonic()
        if not self._started:
            self._schedule.restart(now)
        if not self._schedule.is_due(now):
            return
        self._advance()
        lag = self._schedule.advance(now)
        if lag is not None:
            self._activity.count_and_warn(
                'overruns', f'{lag:.3f} s behind the paced schedule: restarting it from now '
                '(rate_hz * real_time_factor too high for this machine?)')

    def _ready_to_start(self):
        """Return True once an effort topic has a publisher and every known subscriber matched."""
        if not any(sub.get_publisher_count() for sub in self._effort_subs):
            return False
        # A subscriber in the graph whose match is still under way would miss the first samples.
        if not all(publisher.get_subscription_count() >= self.count_subscribers(
                publisher.topic_name) for publisher in self._sample_publishers):
            return False
        # Without lockstep nothing waits later: the sensor topics need a matched reader (an
        # estimator still unknown to this node's graph would not be counted above).
        return self._lockstep or all(publisher.get_subscription_count() > 0
                                     for publisher in self._sample_publishers[:3])

    def _on_tick(self):
        for _ in range(CATCH_UP_SAMPLES):
            sample = self._k
            self._try_advance()
            if self._k == sample:
                return

    def _on_watchdog(self):
        if not self._waiting:
            self._try_advance()  # polls the start gate
            return
        waited = time.monotonic() - self._published_at
        if waited < 0.999 * self._lockstep_timeout:
            return
        self._activity.count_and_warn(
            'lockstep_timeouts',
            f'lockstep: no effort answered the sample stamped {self._stamp_ns * 1e-9:.6f} s '
            f'within lockstep_timeout {self._lockstep_timeout:g} s; stepping with the held '
            f'effort {effort_text(self._hold.effort)}')
        self._waiting = False
        self._try_advance()

    # Simulation ---------------------------------------------------------------------------

    def _advance(self):
        """Step the plant to the next sample time (unless its state is new) and publish it."""
        if not self._started:
            self._started = True
            self._epoch_ns = 0 if self._publish_clock else time.time_ns()
            self._hold.restart(self._epoch_ns)
        if self._state_published and self._released:
            self._step()
        self._k += 1
        self._stamp_ns = self._epoch_ns + round(self._k * NANOSECONDS / self._rate_hz)
        self._publish_sample()

    def _step(self):
        age_ns = self._hold.age_ns(self._stamp_ns)
        effort, timed_out = self._hold.for_sample(self._stamp_ns)
        if timed_out:
            self._activity.count_and_warn(
                'effort_timeouts',
                f'no effort command for {age_ns * 1e-9:.3f} s of sim time (effort_timeout '
                f'{self._hold.timeout_ns * 1e-9:g} s): effort set to 0')
        try:
            self._plant.step(effort, self._dt, self._substeps)
        except ValueError as error:
            self._activity.count_and_error('integration_errors',
                                           f'{error}; stepping with effort 0 instead')
            effort = self._zero
            self._hold.drop()
            self._plant.step(effort, self._dt, self._substeps)
        self._applied = effort
        if self._plant.fallen and not self._fall_logged:
            self._fall_logged = True
            self.get_logger().error(
                f'the body fell (|beta| >= fall_angle {self._plant.params.fall_angle:g} rad) '
                f'at sim time {self._plant.t:.3f} s: integration stopped, truth.fallen = true; '
                'call sim/reset to restart')

    def _publish_sample(self):
        if self._two_axis:
            two_axis_truth = self._plant.truth(self._applied)
            readings = self._sensors.sample(*self._plant.readings())
            truth = two_axis_truth.planar()
        else:
            truth = self._plant.truth(self._applied)
            readings = self._sensors.sample(truth)
        set_nanoseconds(self._stamp, self._stamp_ns)
        vector = self._front_msg.linear_acceleration
        vector.x, vector.y, vector.z = readings.front.tolist()
        vector = self._rear_msg.linear_acceleration
        vector.x, vector.y, vector.z = readings.rear.tolist()
        vector = self._gyro_msg.angular_velocity
        vector.x, vector.y, vector.z = readings.gyro.tolist()
        TRUTH_FIELDS.to_message(truth, self._truth_msg)
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_msg)
        self._front_pub.publish(self._front_msg)
        self._rear_pub.publish(self._rear_msg)
        if self._two_axis:
            vector = self._left_msg.linear_acceleration
            vector.x, vector.y, vector.z = readings.left.tolist()
            self._left_pub.publish(self._left_msg)
        self._gyro_pub.publish(self._gyro_msg)
        self._truth_pub.publish(self._truth_msg)
        if self._two_axis:
            self._publish_two_axis_truth(two_axis_truth)
        self._state_published = True
        self._published_at = time.monotonic()
        if self._lockstep:
            self._waiting = True
            self._watchdog.reset()

    def _publish_two_axis_truth(self, truth):
        msg = self._two_axis_truth_msg
        msg.dea.x, msg.dea.y, msg.dea.z = truth.dea
        for name in TWO_AXIS_TRUTH_FIELDS:
            setattr(msg, name, getattr(truth, name))
        self._two_axis_truth_pub.publish(msg)

    # Inputs -------------------------------------------------------------------------------

    def _on_effort(self, msg):
        self._activity.count('efforts_received')
        # The 3-D plant: a planar command is the pitch torque, no roll torque.
        effort = (0.0, msg.effort) if self._two_axis else msg.effort
        self._offer(msg.mode, effort, msg.header.stamp)

    def _on_two_axis_effort(self, msg):
        self._activity.count('two_axis_efforts_received')
        self._offer(self._mode, (msg.roll, msg.pitch), msg.header.stamp)

    def _offer(self, mode, effort, stamp):
        """Offer a command to the hold; count, log, release the body or the lockstep wait."""
        stamp_ns = to_nanoseconds(stamp)
        accepted, reason = self._hold.offer(mode, effort, stamp_ns, self._stamp_ns)
        if reason == REJECT_MODE:
            self._activity.count_and_error(
                'efforts_rejected_mode',
                f'effort rejected: mode {mode}, but the plant is actuated in '
                f'{self._actuation} mode ({self._mode})')
        elif reason == REJECT_NON_FINITE:
            self._activity.count_and_error(
                'efforts_rejected_non_finite',
                f'effort rejected: {effort_text(effort)} is not finite')
        elif reason == REJECT_STAMP:
            self._activity.count_and_warn(
                'efforts_rejected_stamp',
                f'effort rejected: stamped {stamp_ns * 1e-9:.6f} s, '
                f'{(stamp_ns - self._stamp_ns) * 1e-9:+.3f} s from the latest sample, beyond '
                f'effort_timeout {self._hold.timeout_ns * 1e-9:g} s (the stamp must be that of '
                'the sample it answers; another clock? check use_sim_time)')
        if accepted and not self._released:
            self._released = True
            self.get_logger().info(f'first effort command at {stamp_ns * 1e-9:.6f} s: the body '
                                   'is released')
        if accepted and self._waiting and stamp_ns == self._stamp_ns:
            self._waiting = False
            self._try_advance()

    def _on_reset(self, request, response):
        try:
            if self._two_axis:
                self._plant.reset(pitch=request.beta, pitch_rate=request.omega)
            else:
                self._plant.reset(request.beta, request.omega)
        except ValueError as error:
            response.success = False
            response.message = f'reset rejected: {error}'
            self.get_logger().error(response.message)
            return response
        self._applied = self._zero
        # Efforts stamped before the reset sample answer the previous run.
        self._hold.restart(self._epoch_ns + round((self._k + 1) * NANOSECONDS / self._rate_hz)
                           if self._started else self._hold.run_start_ns)
        self._state_published = False
        self._fall_logged = False
        self._waiting = False
        response.success = True
        response.message = (f'restarted from beta {request.beta:g} rad, omega '
                            f'{request.omega:g} rad/s, base at rest')
        self.get_logger().info(response.message)
        self._try_advance()
        return response

    # Diagnostics --------------------------------------------------------------------------

    def _report(self):
        period = self._activity.new_period()
        published = self._k + 1
        rate = (published - self._samples_reported) / max(period.elapsed, 1e-9)
        self._samples_reported = published
        level, message = OK, 'running'
        problems = period.rose(PROBLEMS)
        if self._plant.fallen:
            level, message = ERROR, 'fallen: integration stopped, call sim/reset'
        elif not self._started:
            level, message = WARN, 'lockstep: waiting for a publisher on effort and subscribers'
        elif problems:
            level, message = WARN, 'since the last report: ' + ', '.join(problems)
        values = {
            'samples': published, 'sample_rate_hz': f'{rate:.1f}',
            'real_time_factor_measured': f'{rate / self._rate_hz:.3f}',
            'sim_time': f'{self._plant.t:.3f}', 'actuation': self._actuation,
            'lockstep': self._lockstep, 'effort': effort_text(self._applied),
            'fallen': self._plant.fallen}
        values.update((name, self._activity.counts[name]) for name in COUNTERS)
        return level, message, values


def main(args=None):
    """Run vdi_sim until Ctrl-C or SIGTERM; return the exit code (2: bad parameter)."""
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
