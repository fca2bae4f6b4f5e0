"""
ROS 2 node vdi_sim: the simulated pendulum, its VDI sensors and ground truth (ros-api.md).

Publishes ``imu/front``, ``imu/rear`` (sensor_msgs/Imu, specific force in the sensor frame),
``gyro`` (sensor_msgs/Imu, pitch rate in angular_velocity.y), ``truth`` (vdi_msgs/PendulumState),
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

- real_time_factor > 0 paces the samples at rate_hz * real_time_factor on the wall clock. After a
  stall the sim catches up in bursts of up to CATCH_UP_SAMPLES samples; more than MAX_LAG_S
  behind, the schedule restarts from now (counted as an overrun; stamps then lag the wall clock).
- real_time_factor = 0 runs as fast as the executor allows.
- lockstep: after publishing sample k the sim waits, up to lockstep_timeout of wall time, for the
  effort stamped t_k, then steps at once (or when the paced time has come). On a timeout it warns
  and steps with the held effort. In lockstep, sample 0 waits until ``effort`` has a publisher
  and every subscriber of the sample topics in the graph is matched (polled every
  lockstep_timeout), so that a loop or a recorder started at the same time does not lose the
  first samples to discovery.

Effort: zero-order hold of the latest accepted command. Rejected (counted, logged, throttled):
a mode other than the actuation, a non-finite effort, a stamp further than effort_timeout from
the latest sample (another clock?). Commands answering samples from before the latest reset are
ignored. A held command older than effort_timeout (sim time, from its stamp to the current
sample) drops to zero with a warning.

Fallen: once |beta| >= fall_angle the plant stops integrating; the node keeps publishing the
readings and truth (fallen = true) and logs it once per fall; sim/reset restarts it.

Parameters: real_time_factor, lockstep, lockstep_timeout and effort_timeout can be set at run
time; every other parameter is read-only (structural, fixed at start-up).
"""

from dataclasses import replace
import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu
from vdi_common.diagnostics import DiagnosticsPublisher, ERROR, OK, WARN
from vdi_common.log_throttle import LogThrottle
from vdi_common.node_main import run_node
from vdi_common.parameters import Parameter, ParameterError, ParameterTable, SHARED_PARAMETERS
from vdi_msgs.msg import EffortCommand, PendulumState
from vdi_msgs.srv import ResetSim
from vdi_sim.plant import ACTUATIONS, Plant, PlantParams
from vdi_sim.profiles import make_profile, PROFILE_KINDS
from vdi_sim.sensors import Geometry, SensorSimulator

NANOSECONDS = 1_000_000_000
# Paced and late, at most this many samples go out back to back (the publishers' depth)...
CATCH_UP_SAMPLES = 10
# ...and further behind than this (s, or CATCH_UP_SAMPLES periods if longer), the schedule
# restarts from now.
MAX_LAG_S = 0.2
LOG_PERIOD = 2.0   # s between two logs of the same kind
# Set at run time through the parameter callback; the rest is read-only.
DYNAMIC = ('real_time_factor', 'lockstep', 'lockstep_timeout', 'effort_timeout', 'paused')

# The plant and the sensors are built once: the shared geometry is read-only here.
PARAMETERS = [replace(row, read_only=True) for row in SHARED_PARAMETERS] + [
    Parameter('rate_hz', 100.0, 'sensor sample rate, Hz', low=1.0, high=2000.0,
              read_only=True),
    Parameter('substeps', 4, 'RK4 steps per sample', low=1, high=1000, read_only=True),
    Parameter('mass', 85.0, 'm, kg', low=1e-3, high=1e5, read_only=True),
    Parameter('com_distance', 1.25, 'r_C, m: base O to the centre of mass', low=1e-3,
              high=100.0, read_only=True),
    Parameter('inertia_com', 22.95, 'I_C, kg m^2: inertia about the centre of mass', low=1e-6,
              high=1e7, read_only=True),
    Parameter('damping', 2.0, 'K_d, N m s/rad: joint damping', low=0.0, high=1e5,
              read_only=True),
    Parameter('actuation', 'torque', 'effort: torque at the base, or force on a massless base',
              choices=ACTUATIONS, read_only=True),
    Parameter('initial_beta', 0.1745, 'rad: body pitch from gravity at start, |.| < fall_angle',
              low=-math.pi, high=math.pi, read_only=True),
    Parameter('initial_omega', 0.0, 'rad/s: body pitch rate at start', low=-100.0, high=100.0,
              read_only=True),
    Parameter('accel_noise_density', 1.57e-3, 'm/s^2/sqrt(Hz): accelerometer white noise',
              low=0.0, high=10.0, read_only=True),
    Parameter('gyro_noise_density', 2.62e-4, 'rad/s/sqrt(Hz): gyro white noise', low=0.0,
              high=10.0, read_only=True),
    Parameter('gyro_bias', 0.0, 'rad/s: constant gyro bias', low=-10.0, high=10.0,
              read_only=True),
    Parameter('seed', 0, 'seed of the sensor noise generator', low=0, high=2 ** 31 - 1,
              read_only=True),
    Parameter('base_profile', 'none', 'horizontal base acceleration (torque actuation only)',
              choices=PROFILE_KINDS, read_only=True),
    Parameter('base_amplitude', 2.0, 'm/s^2: amplitude of base_profile', low=-100.0,
              high=100.0, read_only=True),
    Parameter('base_period', 4.0, 's: period of base_profile (step: at half of it)', low=1e-3,
              high=1e5, read_only=True),
    Parameter('heave_amplitude', 0.0, 'm/s^2: vertical sine acceleration of the base',
              low=-100.0, high=100.0, read_only=True),
    Parameter('heave_period', 4.0, 's: period of the heave sine', low=1e-3, high=1e5,
              read_only=True),
    Parameter('real_time_factor', 1.0, 'sim time per wall time; 0 = as fast as possible',
              low=0.0, high=1000.0),
    Parameter('lockstep', False, 'wait for the effort answering each sample'),
    Parameter('paused', False, 'publish and step nothing until set false (e.g. until a '
              'recorder is matched)'),
    Parameter('lockstep_timeout', 1.0, 's of wall time to wait for that effort', low=1e-3,
              high=3600.0),
    Parameter('effort_timeout', 0.1, 's of sim time after which a held effort drops to zero',
              low=1e-3, high=3600.0),
    Parameter('fall_angle', 1.5708, 'rad: |beta| at which the body lies on the ground',
              low=1e-3, high=math.pi, read_only=True),
    Parameter('publish_clock', False, 'publish /clock; stamps are then sim time from 0',
              read_only=True),
]

COUNTERS = ('efforts_received', 'efforts_rejected_mode', 'efforts_rejected_non_finite',
            'efforts_rejected_stamp', 'effort_timeouts', 'lockstep_timeouts', 'overruns',
            'integration_errors')
# A rise of any of these since the last report makes /diagnostics WARN.
PROBLEMS = COUNTERS[1:]


def check_parameters(values):
    """Return why the whole set cannot run together, or None."""
    if values['actuation'] == 'acceleration' and values['base_profile'] != 'none':
        return ("parameter 'base_profile': must be none with actuation acceleration (a_h "
                'follows from the force; heave_amplitude may be set)')
    if abs(values['initial_beta']) >= values['fall_angle']:
        return (f"parameter 'initial_beta': |{values['initial_beta']}| is at or beyond "
                f"fall_angle {values['fall_angle']}")
    return None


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


def stamp_nanoseconds(stamp):
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * NANOSECONDS + stamp.nanosec


class SimNode(Node):
    """The vdi_sim node; see the module docstring."""

    def __init__(self, **kwargs):
        """Declare and check the parameters, build the plant and sensors, start publishing."""
        super().__init__('vdi_sim', namespace='vdi', **kwargs)
        self._table = ParameterTable(PARAMETERS, check_parameters)
        values = self._table.declare(self)
        try:
            self._build_model(values)
        except ValueError as error:
            raise ParameterError(str(error)) from error
        self._rate_hz = values['rate_hz']
        self._dt = 1.0 / self._rate_hz
        self._substeps = values['substeps']
        self._actuation = values['actuation']
        self._mode = ACTUATIONS.index(self._actuation)
        self._publish_clock = values['publish_clock']
        self._init_state()
        self._init_messages()
        self._init_ros()
        self._configure_timing()
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.get_logger().info(
            f'{self._actuation} actuation at {self._rate_hz:g} Hz, {self._substeps} RK4 '
            f'substeps, real_time_factor {self._rtf:g}, lockstep {self._lockstep}; stamps: '
            + ('sim time from 0 on /clock' if self._publish_clock
               else 'wall time at start + sim time'))

    def _build_model(self, values):
        params = PlantParams(
            mass=values['mass'], com_distance=values['com_distance'],
            inertia_com=values['inertia_com'], damping=values['damping'],
            gravity=values['gravity'], fall_angle=values['fall_angle'])
        profile = make_profile(values['base_profile'], values['base_amplitude'],
                               values['base_period'], values['heave_amplitude'],
                               values['heave_period'])
        self._plant = Plant(params, values['actuation'], profile, values['initial_beta'],
                            values['initial_omega'])
        geometry = Geometry(values['sensor_distance'], values['sensor_baseline'])
        self._sensors = SensorSimulator(
            geometry, values['gravity'], values['rate_hz'], values['accel_noise_density'],
            values['gyro_noise_density'], values['gyro_bias'], values['seed'])

    def _init_state(self):
        self._k = -1                  # index of the latest published sample
        self._started = False
        self._paused = False
        self._stamp_ns = None         # stamp of the latest published sample
        self._epoch_ns = 0
        self._run_start_ns = 0        # stamp of the first sample since start or reset
        self._state_published = False  # the plant state is already out: step before the next
        self._applied = 0.0           # effort held over the interval before the current state
        self._effort = 0.0            # latest accepted command
        self._effort_stamp_ns = None  # None: no command held
        self._waiting = False         # lockstep: the latest sample awaits its effort
        self._published_at = 0.0      # wall (monotonic) time of the latest sample
        self._due = 0.0               # wall (monotonic) time the next paced sample is due
        self._rtf = None
        self._fall_logged = False
        self._counts = dict.fromkeys(COUNTERS, 0)
        self._throttle = LogThrottle(LOG_PERIOD)
        self._reported = (dict(self._counts), 0, time.monotonic())

    def _init_messages(self):
        accel_variance = self._sensors.accel_sigma ** 2
        gyro_variance = self._sensors.gyro_sigma ** 2
        self._front_msg = imu_message('vdi_front', accel_variance=accel_variance)
        self._rear_msg = imu_message('vdi_rear', accel_variance=accel_variance)
        self._gyro_msg = imu_message('vdi_gyro', gyro_variance=gyro_variance)
        self._truth_msg = PendulumState(mode=self._mode)
        self._truth_msg.header.frame_id = 'world'
        self._clock_msg = ClockMsg()
        # One stamp object shared by every message of a sample: set once, published five times.
        self._stamp = self._truth_msg.header.stamp
        for msg in (self._front_msg, self._rear_msg, self._gyro_msg):
            msg.header.stamp = self._stamp
        self._clock_msg.clock = self._stamp

    def _init_ros(self):
        # No QoS event handlers on the per-sample publishers: their eight cost the executor
        # 25-35 us per sample (measured), a tenth of the node's CPU; subscribers still report
        # incompatible QoS on their side.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self._front_pub = self.create_publisher(Imu, 'imu/front', 10, event_callbacks=quiet)
        self._rear_pub = self.create_publisher(Imu, 'imu/rear', 10, event_callbacks=quiet)
        self._gyro_pub = self.create_publisher(Imu, 'gyro', 10, event_callbacks=quiet)
        self._truth_pub = self.create_publisher(PendulumState, 'truth', 10,
                                                event_callbacks=quiet)
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', 10, event_callbacks=quiet)
                           if self._publish_clock else None)
        self._sample_publishers = (self._front_pub, self._rear_pub, self._gyro_pub,
                                   self._truth_pub)
        self._effort_sub = self.create_subscription(
            EffortCommand, 'effort', self._on_effort, 10,
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_effort_matched))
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
        if self._paused and not values['paused']:
            self._due = time.monotonic()   # resume the paced schedule from now
        self._paused = values['paused']
        self._lockstep = values['lockstep']
        self._lockstep_timeout = values['lockstep_timeout']
        self._effort_timeout_ns = round(values['effort_timeout'] * NANOSECONDS)
        if values['real_time_factor'] != self._rtf:
            self._rtf = values['real_time_factor']
            if self._rtf > 0.0:
                self._period = self._dt / self._rtf
                self._tick.timer_period_ns = round(self._period * NANOSECONDS)
                self._tick.reset()
                self._due = time.monotonic()
                self._max_lag = max(MAX_LAG_S, CATCH_UP_SAMPLES * self._period)
            else:
                self._tick.cancel()
        self._watchdog.timer_period_ns = round(self._lockstep_timeout * NANOSECONDS)
        if self._lockstep:
            self._watchdog.reset()
        else:
            self._watchdog.cancel()
            self._waiting = False
        self._try_advance()

    def _on_parameters_set(self, parameters):
        if any(parameter.name in DYNAMIC for parameter in parameters):
            self._configure_timing()

    def _on_effort_matched(self, status):
        if status.current_count > 0:
            self._try_advance()

    def _try_advance(self):
        """Publish the next sample if nothing holds it back (lockstep, pacing, start gate)."""
        if self._waiting or self._paused:
            return
        if not self._started and self._lockstep and not self._ready_to_start():
            return
        if self._rtf == 0.0:
            self._advance()
            if not self._lockstep:
                self._free_run.trigger()
            return
        now = time.monotonic()
        if not self._started:
            self._due = now
        # Half a period early counts as on time: the timer grid and the schedule may be skewed.
        if now < self._due - 0.5 * self._period:
            return
        self._advance()
        self._due += self._period
        if now - self._due > self._max_lag:
            if self._throttle.due('overrun'):
                self.get_logger().warning(
                    f'{now - self._due:.3f} s behind the paced schedule: restarting it from '
                    'now (rate_hz * real_time_factor too high for this machine?)'
                    f'{self._throttle.suffix}')
            self._counts['overruns'] += 1
            self._due = now + self._period

    def _ready_to_start(self):
        """Return True once effort has a publisher and every known subscriber is matched."""
        if self._effort_sub.get_publisher_count() == 0:
            return False
        # A subscriber in the graph whose match is still under way would miss the first samples.
        return all(publisher.get_subscription_count() >= self.count_subscribers(
            publisher.topic_name) for publisher in self._sample_publishers)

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
        self._counts['lockstep_timeouts'] += 1
        if self._throttle.due('lockstep_timeout'):
            self.get_logger().warning(
                f'lockstep: no effort answered the sample stamped {self._stamp_ns * 1e-9:.6f} s '
                f'within lockstep_timeout {self._lockstep_timeout:g} s; stepping with the held '
                f'effort {self._effort:g}{self._throttle.suffix}')
        self._waiting = False
        self._try_advance()

    # Simulation ---------------------------------------------------------------------------

    def _advance(self):
        """Step the plant to the next sample time (unless its state is new) and publish it."""
        if not self._started:
            self._started = True
            self._epoch_ns = 0 if self._publish_clock else time.time_ns()
            self._run_start_ns = self._epoch_ns
        if self._state_published:
            self._step()
        self._k += 1
        self._stamp_ns = self._epoch_ns + round(self._k * NANOSECONDS / self._rate_hz)
        self._publish_sample()

    def _step(self):
        effort = self._effort_to_apply()
        try:
            self._plant.step(effort, self._dt, self._substeps)
        except ValueError as error:
            self._counts['integration_errors'] += 1
            if self._throttle.due('integration'):
                self.get_logger().error(
                    f'{error}; stepping with effort 0 instead{self._throttle.suffix}')
            effort = self._effort = 0.0
            self._effort_stamp_ns = None
            self._plant.step(effort, self._dt, self._substeps)
        self._applied = effort
        if self._plant.fallen and not self._fall_logged:
            self._fall_logged = True
            self.get_logger().error(
                f'the body fell (|beta| >= fall_angle {self._plant.params.fall_angle:g} rad) '
                f'at sim time {self._plant.t:.3f} s: integration stopped, truth.fallen = true; '
                'call sim/reset to restart')

    def _effort_to_apply(self):
        """Return the held effort, or 0 once it is older than effort_timeout."""
        if (self._effort_stamp_ns is not None
                and self._stamp_ns - self._effort_stamp_ns > self._effort_timeout_ns):
            self._counts['effort_timeouts'] += 1
            if self._throttle.due('effort_timeout'):
                age = (self._stamp_ns - self._effort_stamp_ns) * 1e-9
                self.get_logger().warning(
                    f'no effort command for {age:.3f} s of sim time (effort_timeout '
                    f'{self._effort_timeout_ns * 1e-9:g} s): effort set to 0'
                    f'{self._throttle.suffix}')
            self._effort = 0.0
            self._effort_stamp_ns = None
        return self._effort

    def _publish_sample(self):
        truth = self._plant.truth(self._applied)
        readings = self._sensors.sample(truth)
        self._stamp.sec, self._stamp.nanosec = divmod(self._stamp_ns, NANOSECONDS)
        vector = self._front_msg.linear_acceleration
        vector.x, vector.y, vector.z = readings.front.tolist()
        vector = self._rear_msg.linear_acceleration
        vector.x, vector.y, vector.z = readings.rear.tolist()
        vector = self._gyro_msg.angular_velocity
        vector.x, vector.y, vector.z = readings.gyro.tolist()
        msg = self._truth_msg
        msg.beta = truth.beta
        msg.omega = truth.omega
        msg.omega_dot = truth.omega_dot
        msg.theta = truth.theta
        msg.phi = truth.phi
        msg.g_tilde = truth.g_tilde
        msg.base_position = truth.base_position
        msg.base_velocity = truth.base_velocity
        msg.base_acceleration = truth.base_acceleration
        msg.base_vertical_acceleration = truth.base_vertical_acceleration
        msg.effort = truth.effort
        msg.fallen = truth.fallen
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_msg)
        self._front_pub.publish(self._front_msg)
        self._rear_pub.publish(self._rear_msg)
        self._gyro_pub.publish(self._gyro_msg)
        self._truth_pub.publish(msg)
        self._state_published = True
        self._published_at = time.monotonic()
        if self._lockstep:
            self._waiting = True
            self._watchdog.reset()

    # Inputs -------------------------------------------------------------------------------

    def _on_effort(self, msg):
        self._counts['efforts_received'] += 1
        if msg.mode != self._mode:
            self._counts['efforts_rejected_mode'] += 1
            if self._throttle.due('effort_mode'):
                self.get_logger().error(
                    f'effort rejected: mode {msg.mode}, but the plant is actuated in '
                    f'{self._actuation} mode ({self._mode}){self._throttle.suffix}')
            return
        if not math.isfinite(msg.effort):
            self._counts['efforts_rejected_non_finite'] += 1
            if self._throttle.due('effort_non_finite'):
                self.get_logger().error(
                    f'effort rejected: {msg.effort} is not finite{self._throttle.suffix}')
            return
        if self._stamp_ns is None:
            return  # no sample yet: nothing to answer
        stamp_ns = stamp_nanoseconds(msg.header.stamp)
        age_ns = self._stamp_ns - stamp_ns
        if abs(age_ns) > self._effort_timeout_ns:
            self._counts['efforts_rejected_stamp'] += 1
            if self._throttle.due('effort_stamp'):
                self.get_logger().warning(
                    f'effort rejected: stamped {stamp_ns * 1e-9:.6f} s, {-age_ns * 1e-9:+.3f} s '
                    f'from the latest sample, beyond effort_timeout '
                    f'{self._effort_timeout_ns * 1e-9:g} s (the stamp must be that of the sample '
                    f'it answers; another clock? check use_sim_time){self._throttle.suffix}')
            return
        if stamp_ns < self._run_start_ns:
            return  # answers a sample from before the latest reset
        self._effort = msg.effort
        self._effort_stamp_ns = stamp_ns
        if self._waiting and stamp_ns == self._stamp_ns:
            self._waiting = False
            self._try_advance()

    def _on_reset(self, request, response):
        try:
            self._plant.reset(request.beta, request.omega)
        except ValueError as error:
            response.success = False
            response.message = f'reset rejected: {error}'
            self.get_logger().error(response.message)
            return response
        self._applied = self._effort = 0.0
        self._effort_stamp_ns = None
        self._state_published = False
        self._fall_logged = False
        # Efforts stamped before the reset sample answer the previous run.
        if self._started:
            self._run_start_ns = self._epoch_ns + round(
                (self._k + 1) * NANOSECONDS / self._rate_hz)
        self._waiting = False
        response.success = True
        response.message = (f'restarted from beta {request.beta:g} rad, omega '
                            f'{request.omega:g} rad/s, base at rest')
        self.get_logger().info(response.message)
        self._try_advance()
        return response

    # Diagnostics --------------------------------------------------------------------------

    def _report(self):
        counts, samples, reported_at = self._reported
        now = time.monotonic()
        elapsed = max(now - reported_at, 1e-9)
        published = self._k + 1
        rate = (published - samples) / elapsed
        self._reported = (dict(self._counts), published, now)
        level, message = OK, 'running'
        problems = [name for name in PROBLEMS if self._counts[name] > counts[name]]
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
            'lockstep': self._lockstep, 'effort': self._applied, 'fallen': self._plant.fallen}
        values.update(self._counts)
        return level, message, values


def main(args=None):
    """Run vdi_sim until Ctrl-C or SIGTERM; return the exit code (2: bad parameter)."""
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
