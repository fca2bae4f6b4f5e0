"""
ROS 2 node vdi_controller: the adaptive balance controller on the inclination topic.

Each `inclination` is converted to an Estimate and answered by the pure controller of
vdi_controller.adaptive: `effort` (stamped with the inclination's stamp), `controller/state`
and, when `forward_command_topic` is set, the effort as a one-element Float64MultiArray for
ros2_control's JointGroupEffortController.

Statuses (vdi_msgs/ControllerState):
* ACTIVE: the effort answers the inclination with the same stamp.
* HOLD: effort 0 while `enabled` is false, before the first usable inclination, and after a
  mode switch or controller/reset until the next one.
* STALE_INPUT: no usable inclination for input_timeout s of node time (a timer that re-arms
  itself for the moment the newest one gets that old, so it wakes the node about once per
  input_timeout; it follows /clock with use_sim_time): effort 0 at once, stamped now.
* FALLEN: |theta| (torque mode) or |beta| (acceleration mode) beyond max_inclination: effort 0
  on every inclination, latched until controller/reset.
INVALID inclinations are never acted on: the effort last sent stays, and is sent again stamped
with theirs (only on `effort`: a lockstep sim waiting for the answer steps on at once), they
are counted and warned about, and the adaptation does not integrate across them. The same holds
for an inclination whose fields the law needs are not finite (beta is NaN when the DEA tilt is
unknown). A run of them is no input: STALE_INPUT follows after input_timeout. DEGRADED
inclinations are acted on. In controller/state, error and filtered_error are NaN whenever the
law was not evaluated.

Two axes (`axes: 2`, torque mode only): the input is `two_axis_inclination` and the answer
`two_axis_effort`, from vdi_controller.two_axis.TwoAxisTorqueController (the torque law on roll
and on pitch, one shared theta_hat); the statuses above hold for the pair (FALLEN when either
axis is beyond max_inclination, effort_limit per axis), the forward copy has two elements
[roll, pitch], and controller/state is not published (it has one axis): /diagnostics gives
both axes' status and effort.

Parameters: the contract's flat names (alpha, k, gamma, theta_hat_initial, theta_hat_min,
theta_hat_max, effort_limit, max_inclination) are always those of the active mode. Each mode
also has a preset, `torque.<name>` and `acceleration.<name>` (the paper's gains with this
project's bounds). At start-up a flat parameter that is not given takes the start-up mode's
preset; a set that switches `mode` loads the new mode's preset into every flat parameter it does
not give itself, so a lone `mode: acceleration` runs the paper's acceleration gains. A switch
restarts the adaptation from theta_hat_initial and publishes effort 0 at once (the units
change); a change of any other controller parameter rebuilds the controller (the adaptation
restarts too); a change of a preset takes effect at the next switch to its mode. Lists have 3
elements in torque mode and 4 in acceleration mode; a set that breaks this, or anything else the
controller rejects, changes nothing and reports why.
"""

import math

from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.validate_topic_name import validate_topic_name
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from vdi_common.activity import Activity
from vdi_common.actuation import mode_code
from vdi_common.diagnostics import DiagnosticsPublisher, ERROR, OK, WARN
from vdi_common.messages import FieldMap
from vdi_common.node_main import run_node
from vdi_common.parameters import ParameterTable
from vdi_common.qos import quiet_publisher, quiet_subscription, sensor_data_qos
from vdi_common.stamps import to_seconds
from vdi_controller.adaptive import ControlOutput, STATUS_ACTIVE, STATUS_FALLEN
from vdi_controller.adaptive import STATUS_HOLD, STATUS_STALE_INPUT
from vdi_controller.parameters import build_controller, CONTROLLER_SCHEMA, LAW_PARAMETERS
from vdi_controller.parameters import mode_parameter_document, MODE_PARAMETERS
from vdi_controller.presets import PRESETS, THETA_HAT_ORDER
from vdi_controller.two_axis import TwoAxisControl
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_OK
from vdi_estimator.inclination import INCLINATION_FIELDS, TWO_AXIS_INCLINATION_FIELDS
from vdi_msgs.msg import ControllerState, EffortCommand, Inclination, TwoAxisEffort
from vdi_msgs.msg import TwoAxisInclination
import yaml

# Sensor-data QoS, but 1 s deep at 1 kHz: the default depth of 5 drops under a stall.
INPUT_DEPTH = 1000
STATUS_NAMES = {STATUS_ACTIVE: 'ACTIVE', STATUS_HOLD: 'HOLD',
                STATUS_STALE_INPUT: 'STALE_INPUT', STATUS_FALLEN: 'FALLEN'}
USABLE_INPUT = (STATUS_OK, STATUS_DEGRADED)
LOG_PERIOD = 2.0   # s between two logs of the same kind
# ControlOutput -> vdi_msgs/ControllerState (the message has no text; header and mode are
# the node's).
CONTROL_FIELDS = FieldMap(ControlOutput, skip=('message',))
COUNTERS = ('received', 'acted_on', 'invalid', 'unusable', 'stale_events', 'saturated')


def check_forward_topic(values):
    """Return why forward_command_topic is not a valid topic name, or None."""
    topic = values['forward_command_topic']
    if topic:
        try:
            validate_topic_name(topic)
        except InvalidTopicNameException as error:
            return f"parameter 'forward_command_topic': {error}"
    return None


class ControllerNode(Node):
    """Answer each usable inclination with an effort; hold effort 0 when that is not possible."""

    def __init__(self, **node_options):
        """Declare the parameters and create the endpoints; node_options go to rclpy's Node."""
        super().__init__('vdi_controller', namespace='vdi', **node_options)
        self._table = ParameterTable(CONTROLLER_SCHEMA, check_forward_topic)
        self._table.declare(self)
        self._applied = dict(self._table.values)
        self._clock = self.get_clock()
        self._controller = build_controller(self._table.values)
        self._mode_code = mode_code(self._table.values['mode'])
        self._fallen = False
        self._status = STATUS_HOLD
        self._last_input_ns = None       # node time of the last usable inclination
        self._input_lost = True          # none yet, or none for input_timeout
        self._activity = Activity(self.get_logger(), LOG_PERIOD)
        self._last_rejection = ''

        self._two_axis = self._table.values['axes'] == 2
        self._command = TwoAxisEffort() if self._two_axis else EffortCommand()
        self._state = ControllerState()
        self._forward = Float64MultiArray(data=[0.0, 0.0] if self._two_axis else [0.0])
        self._effort_publisher = self.create_publisher(
            TwoAxisEffort if self._two_axis else EffortCommand,
            'two_axis_effort' if self._two_axis else 'effort', 10,
            event_callbacks=quiet_publisher())
        self._state_publisher = None if self._two_axis else self.create_publisher(
            ControllerState, 'controller/state', 10, event_callbacks=quiet_publisher())
        self._forward_publisher = None
        self._watchdog = None
        self._configure_forward_publisher()
        self._configure_watchdog()
        if self._two_axis:
            self.create_subscription(
                TwoAxisInclination, 'two_axis_inclination', self._on_two_axis_inclination,
                sensor_data_qos(INPUT_DEPTH), event_callbacks=quiet_subscription())
        else:
            self.create_subscription(
                Inclination, 'inclination', self._on_inclination, sensor_data_qos(INPUT_DEPTH),
                event_callbacks=quiet_subscription())
        self.create_service(Trigger, 'controller/reset', self._on_reset)
        self.create_service(Trigger, 'controller/save_learned', self._on_save_learned)
        self._diagnostics = DiagnosticsPublisher(self, self._report)
        self.add_pre_set_parameters_callback(self._load_mode_presets)
        self.add_post_set_parameters_callback(self._apply_parameters)
        values = self._table.values
        self.get_logger().info(
            f"{values['mode']} mode, axes {values['axes']} (alpha {values['alpha']}, "
            f"k {values['k']}, gamma {values['gamma']}, effort limit {values['effort_limit']}), "
            f"{'enabled' if values['enabled'] else 'disabled'}; waiting for inclination")

    # Inputs.

    def _on_inclination(self, msg):
        self._on_input(msg, INCLINATION_FIELDS.from_message)

    def _on_two_axis_inclination(self, msg):
        self._on_input(msg, lambda m: TWO_AXIS_INCLINATION_FIELDS.from_message(
            m, dea=(m.dea.x, m.dea.y, m.dea.z)))

    def _on_input(self, msg, estimate_of):
        """Answer an inclination message; estimate_of(msg) is its pure estimate."""
        self._activity.count('received')
        stamp = msg.header.stamp
        t = to_seconds(stamp)
        if msg.status not in USABLE_INPUT:
            self._controller.update(t, None)    # no adaptation step across the gap
            self._reject('invalid', f'INVALID inclination ignored: {msg.status_message}')
            self._answer_unchanged(stamp)
            return
        if self._fallen or not self._table.values['enabled']:
            self._input_received()
            self._publish(stamp, self._zero_effort(STATUS_FALLEN if self._fallen else STATUS_HOLD))
            return
        output = self._controller.update(t, estimate_of(msg))
        if output.status == STATUS_HOLD:
            self._reject('unusable', f'inclination ignored: {output.message}')
            self._answer_unchanged(stamp)
            return
        self._input_received()
        if output.status == STATUS_FALLEN:
            self._fallen = True
            self.get_logger().error(
                f'FALLEN: inclination beyond max_inclination '
                f"{self._table.values['max_inclination']} rad; effort 0 until controller/reset")
        else:
            self._activity.count('acted_on')
            self._activity.count('saturated', output.saturated)
        self._publish(stamp, output)

    def _reject(self, kind, text):
        self._last_rejection = text
        self._activity.count_and_warn(kind, text)

    def _input_received(self):
        self._last_input_ns = self._clock.now().nanoseconds
        if self._input_lost:
            self._input_lost = False
            self.get_logger().info('inclination received')

    def _check_input(self):
        """Go to the idle state once no usable inclination came for input_timeout s."""
        if self._input_lost:
            return
        now = self._clock.now()
        if now.nanoseconds < self._last_input_ns:
            # The clock jumped back (a simulation restarted): measure from now on.
            self._last_input_ns = now.nanoseconds
            return
        timeout_ns = round(self._table.values['input_timeout'] * 1e9)
        age_ns = now.nanoseconds - self._last_input_ns
        # Re-armed here, not per inclination (a timer reset wakes the executor: one wait more
        # per set): next when the newest inclination gets input_timeout old.
        self._watchdog.timer_period_ns = timeout_ns - age_ns if age_ns < timeout_ns else timeout_ns
        self._watchdog.reset()
        if age_ns < timeout_ns:
            return
        self._input_lost = True
        self._activity.count('stale_events')
        self.get_logger().warning(
            f"no usable inclination for {self._table.values['input_timeout']} s: effort 0")
        self._restart(now)

    def _on_reset(self, request, response):
        was_fallen = self._fallen
        self._fallen = False
        self._controller.reset()
        self._restart(self._clock.now())
        response.success = True
        response.message = ('adaptive estimates reset to theta_hat_initial '
                            f'{list(self._theta_hat())}'
                            + ('; FALLEN cleared' if was_fallen else ''))
        self.get_logger().info(response.message)
        return response

    def _on_save_learned(self, request, response):
        path = self._table.values['learned_file']
        mode = self._table.values['mode']
        theta_hat = list(self._controller.theta_hat)
        response.success = False
        if not path:
            response.message = 'learned_file is empty: set it to the file to write'
        else:
            try:
                with open(path, 'w') as stream:
                    stream.write(f'# theta_hat of vdi_controller ({mode} mode, '
                                 f'{THETA_HAT_ORDER[mode]}), saved by controller/save_learned; '
                                 f'load after config/vdi.yaml, for a run in {mode} mode\n')
                    yaml.safe_dump(mode_parameter_document(
                        mode, {'theta_hat_initial': theta_hat}, self.get_name()), stream,
                        default_flow_style=None, sort_keys=False)
                response.success = True
                response.message = f'{mode} theta_hat {theta_hat} written to {path}'
            except OSError as error:
                response.message = f'cannot write {path}: {error.strerror}'
        (self.get_logger().info if response.success else self.get_logger().warning)(
            f'save_learned: {response.message}')
        return response

    # Outputs.

    def _publish(self, stamp, output):
        """Publish the effort of a ControlOutput, its forward copy and the state."""
        self._status = output.status
        command = self._command
        command.header.stamp = stamp
        if self._two_axis:
            command.roll, command.pitch = output.effort
        else:
            command.mode = self._mode_code
            command.effort = output.effort
        self._effort_publisher.publish(command)
        if self._forward_publisher is not None:
            self._forward.data = list(output.effort) if self._two_axis else [output.effort]
            self._forward_publisher.publish(self._forward)
        if self._state_publisher is None:
            return
        state = CONTROL_FIELDS.to_message(output, self._state)
        state.header.stamp = stamp
        state.mode = self._mode_code
        self._state_publisher.publish(state)

    def _answer_unchanged(self, stamp):
        """Send the effort last sent again (0 before any), stamped as the sample it answers."""
        command = self._command
        command.header.stamp = stamp
        if not self._two_axis:
            command.mode = self._mode_code
        self._effort_publisher.publish(command)

    def _theta_hat(self):
        """Return the adaptive estimate (with axes 2: the roll axis's, shared by default)."""
        return (self._controller.axes[0] if self._two_axis else self._controller).theta_hat

    def _zero_effort(self, status):
        """Return the output of a sample the law was not evaluated on: effort 0, no error."""
        if self._two_axis:
            return TwoAxisControl(*(ControlOutput(0.0, 0.0, False, math.nan, math.nan,
                                                  axis.theta_hat, status)
                                    for axis in self._controller.axes))
        return ControlOutput(0.0, 0.0, False, math.nan, math.nan, self._controller.theta_hat,
                             status)

    def _restart(self, now):
        """Publish effort 0 at once with the status that holds until the next inclination."""
        self._controller.update(0.0, None)    # the next update starts a new time reference
        if self._fallen:
            status = STATUS_FALLEN
        elif self._table.values['enabled'] and self._input_lost and \
                self._last_input_ns is not None:
            status = STATUS_STALE_INPUT
        else:
            status = STATUS_HOLD
        self._publish(now.to_msg(), self._zero_effort(status))

    def _report(self):
        period = self._activity.new_period()
        rate = period.rate('received')
        rejected_now = period.changes['invalid'] + period.changes['unusable']
        values = self._table.values
        status = self._status
        if status == STATUS_FALLEN:
            level, message = ERROR, 'FALLEN: effort 0 until controller/reset'
        elif status == STATUS_STALE_INPUT:
            level, message = ERROR, f"no usable inclination for {values['input_timeout']} s"
        elif status == STATUS_HOLD:
            level, message = (OK, 'disabled') if not values['enabled'] else \
                (WARN, 'waiting for inclination')
        elif rejected_now:
            level, message = WARN, f'active; {rejected_now} inclinations ignored'
        else:
            level, message = OK, 'active'
        report = {
            'status': STATUS_NAMES[status], 'mode': values['mode'],
            'enabled': values['enabled'], 'input rate (Hz)': f'{rate:.1f}',
            **{kind: self._activity.counts[kind] for kind in COUNTERS},
            'last ignored inclination': self._last_rejection}
        if self._two_axis:
            report.update({'axes': 2, 'effort roll': self._command.roll,
                           'effort pitch': self._command.pitch,
                           'theta_hat roll': list(self._controller.axes[0].theta_hat),
                           'theta_hat pitch': list(self._controller.axes[1].theta_hat)})
        else:
            report.update({'effort': self._command.effort, 'theta_hat': list(self._theta_hat())})
        return level, message, report

    # Parameters.

    def _load_mode_presets(self, parameters):
        """Add the new mode's preset for every flat parameter a mode switch does not give."""
        given = {parameter.name: parameter for parameter in parameters}
        mode = given['mode'].value if 'mode' in given else None
        # Anything but a new, valid mode is left to the validation.
        if not isinstance(mode, str) or mode not in PRESETS or \
                mode == self._table.values['mode']:
            return parameters
        loaded = []
        for name in MODE_PARAMETERS:
            if name in given:
                continue
            preset = given.get(f'{mode}.{name}')
            loaded.append(RosParameter(name, preset.type_, preset.value) if preset else
                          RosParameter(name, value=self._table.values[f'{mode}.{name}']))
        return list(parameters) + loaded

    def _apply_parameters(self, parameters):
        values = self._table.values
        changed = {name for name, value in values.items() if value != self._applied[name]}
        self._applied = dict(values)
        if changed & set(LAW_PARAMETERS):
            self._controller = build_controller(values)
            self._mode_code = mode_code(values['mode'])
            cause = (f"switched to {values['mode']} mode" if 'mode' in changed else
                     f"{', '.join(sorted(changed))} changed")
            self.get_logger().info(
                f'{cause}: adaptation restarts from theta_hat_initial '
                f"{values['theta_hat_initial']}")
        if 'input_timeout' in changed:
            self._configure_watchdog()
        if 'forward_command_topic' in changed:
            self._configure_forward_publisher()
        if changed & {'mode', 'enabled'}:
            self._restart(self._clock.now())

    def _configure_watchdog(self):
        if self._watchdog is not None:
            self.destroy_timer(self._watchdog)
        self._watchdog = self.create_timer(self._table.values['input_timeout'],
                                           self._check_input)   # re-armed by _check_input

    def _configure_forward_publisher(self):
        if self._forward_publisher is not None:
            self.destroy_publisher(self._forward_publisher)
            self._forward_publisher = None
        topic = self._table.values['forward_command_topic']
        if topic:
            self._forward_publisher = self.create_publisher(
                Float64MultiArray, topic, 10, event_callbacks=quiet_publisher())


def main(args=None):
    """Run the node until Ctrl-C or SIGTERM; exit code 2 on a bad parameter."""
    return run_node(ControllerNode, args)
