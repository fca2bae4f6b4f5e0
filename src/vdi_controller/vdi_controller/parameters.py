"""
The vdi_controller node's parameters and what they build (ROS-free).

`CONTROLLER_SCHEMA` is the one list of the controller's parameters: the node declares it, and
the harness twin of a ROS run and the analysis tools resolve parameter files against it.

The contract's flat names (alpha, k, gamma, theta_hat_initial, theta_hat_min, theta_hat_max,
effort_limit, max_inclination) and those of the settled gain set (settled_alpha, settled_k,
settle_band, release_band, settle_dwell, settle_filter, settle_min_sd) are the active mode's.
Each mode also has a preset, `torque.<name>` and `acceleration.<name>` (`presets.PRESETS`); at
start-up a flat parameter that is not given takes the start-up mode's preset.
"""

import functools
import math

from vdi_common.actuation import ACTUATIONS
from vdi_common.schema import Parameter, Schema, SHARED_PARAMETERS
from vdi_controller.adaptive import ACCELERATION_TARGETS, make_controller
from vdi_controller.presets import PRESETS, THETA_HAT_ORDER
from vdi_controller.two_axis import TwoAxisTorqueController

DEFAULT_MODE = 'torque'
# The parameters that differ per mode: (description, low, high).
MODE_PARAMETERS = {
    'alpha': ('gain of the filtered error r = de/dt + alpha e, > 0.5', 0.5, 1e4),
    'k': ('feedback gain on the filtered error r, > 0.5', 0.5, 1e6),
    'gamma': ('diagonal of the adaptation gain Gamma, in the order of theta_hat', 0.0, 1e9),
    'theta_hat_initial': ('theta_hat at start, after a mode switch and on controller/reset',
                          -1e9, 1e9),
    'theta_hat_min': ('lower projection bound of each theta_hat element (-.inf: none)',
                      None, None),
    'theta_hat_max': ('upper projection bound of each theta_hat element (.inf: none)',
                      None, None),
    'effort_limit': ('limit of |effort|, > 0: N m in torque mode, N in acceleration mode',
                     0.0, 1e7),
    'max_inclination': ('rad, < pi/2: beyond this |theta| (torque mode) or |beta| '
                        '(acceleration mode) the controller latches FALLEN', 0.0, math.pi / 2),
    'settled_alpha': ('alpha once the loop has settled (settle_band, settle_dwell), 0 or > 0.5; '
                      '0: alpha throughout', 0.0, 1e4),
    'settled_k': ('k once the loop has settled, 0 or > 0.5; 0: k throughout (both 0: no '
                  'schedule, fixed gains)', 0.0, 1e6),
    'settle_band': ('rad: the law takes the settled gains once the filtered error has stayed '
                    'within it for settle_dwell', 0.0, math.pi / 2),
    'release_band': ('rad, > settle_band: a filtered error beyond it returns the law to alpha '
                     'and k at once', 0.0, math.pi / 2),
    'settle_dwell': ('s the filtered error must stay within settle_band', 0.0, 60.0),
    'settle_filter': ('s, time constant of the complementary filter (the rate predicts, the '
                      'error corrects) the schedule watches the error through, and the settled '
                      'law regulates; 0: the raw error', 0.0, 10.0),
    'settle_min_sd': ('rad: the loop settles only while the estimate reports at least this sd '
                      'of the watched angle (a quieter one gains nothing from the settled '
                      'gains); 0: always', 0.0, math.pi / 2),
}
# A change of any of these rebuilds the pure controller (the adaptation restarts).
LAW_PARAMETERS = ('mode', 'acceleration_target', 'gravity', *MODE_PARAMETERS)


def _preset_value(name, values):
    """Return the start-up mode's preset of name (the start-up default of the flat name)."""
    value = values[f"{values['mode']}.{name}"]
    return list(value) if isinstance(value, list) else value


def _rows():
    gravity = next(row for row in SHARED_PARAMETERS if row.name == 'gravity')
    rows = [
        # The shared row: the acceleration mode's regressor needs the sim's gravity.
        gravity,
        Parameter('mode', DEFAULT_MODE, 'effort commanded: torque at the base (N m) or '
                  'horizontal force on the base (N); a switch loads the mode preset',
                  choices=ACTUATIONS),
        Parameter('acceleration_target', 'dea', 'acceleration mode: lean the body onto the '
                  'DEA (the paper) or bring it upright', choices=ACCELERATION_TARGETS),
    ]
    for mode, preset in PRESETS.items():
        size = len(preset['gamma'])
        for name, (description, low, high) in MODE_PARAMETERS.items():
            rows.append(Parameter(
                f'{mode}.{name}', preset[name],
                f'{mode} mode preset of {name}, loaded by a switch to {mode}: {description}'
                + (f'; theta_hat is {THETA_HAT_ORDER[mode]}' if 'theta_hat' in name else ''),
                low=low, high=high, length=size if isinstance(preset[name], list) else None))
    for name, (description, low, high) in MODE_PARAMETERS.items():
        lengths = ' (3 elements in torque mode, 4 in acceleration mode)' \
            if isinstance(PRESETS[DEFAULT_MODE][name], list) else ''
        rows.append(Parameter(
            name, PRESETS[DEFAULT_MODE][name], f'active mode: {description}{lengths}',
            low=low, high=high, default_from=functools.partial(_preset_value, name)))
    rows += [
        Parameter('input_timeout', 0.1, 's of node time without a usable inclination before '
                  'STALE_INPUT (effort 0)', low=0.001, high=60.0),
        Parameter('enabled', True, 'act on inclinations; false: HOLD with effort 0'),
        Parameter('forward_command_topic', '', 'also publish the effort there as '
                  'std_msgs/Float64MultiArray (ros2_control effort controller); empty: off'),
        Parameter('learned_file', '', 'where controller/save_learned writes the adaptation '
                  'theta_hat as a parameter file that starts the next run from it; empty: the '
                  'service refuses'),
        Parameter('axes', 1, '1: inclination -> effort; 2: two_axis_inclination -> '
                  'two_axis_effort, the torque law on roll and pitch with one shared theta_hat '
                  '(torque mode only)', low=1, high=2, read_only=True),
    ]
    return rows


def mode_parameter_document(mode, values, node='vdi_controller'):
    """
    Return a controller parameter file (mapping) that sets mode parameters {name: value} of mode.

    Each is set as the mode's preset (taken at a switch to the mode) and as the flat parameter
    (taken at start-up, over config/vdi.yaml's when loaded after it): a file for runs in mode.
    """
    def plain():   # fresh lists each time: rcl's YAML parser refuses aliases
        return {name: [float(v) for v in value] if isinstance(value, (list, tuple)) else value
                for name, value in values.items()}
    return {f'/**/{node}': {'ros__parameters': {**plain(), mode: plain()}}}


def controller_arguments(values, preset=None):
    """Return (mode, keyword arguments of make_controller) of the active mode or a preset."""
    mode = preset or values['mode']
    prefix = f'{preset}.' if preset else ''
    arguments = {name: values[prefix + name] for name in MODE_PARAMETERS}
    if mode == 'acceleration':
        arguments.update(acceleration_target=values['acceleration_target'],
                         gravity=values['gravity'])
    return mode, arguments


def build_controller(values, preset=None):
    """
    Return the pure controller of the active mode, or of a preset's mode with its values.

    With axes 2 the active one is a TwoAxisTorqueController of the torque mode's values.
    """
    mode, arguments = controller_arguments(values, preset)
    if preset is None and values['axes'] == 2:
        return TwoAxisTorqueController(**arguments)
    return make_controller(mode, **arguments)


def check_controller_parameters(values):
    """Return why the whole parameter set cannot run, or None."""
    if values['axes'] == 2 and values['mode'] != 'torque':
        return ("parameter 'mode': axes 2 runs the torque law only (two_axis_effort is a "
                'torque about x_b and y_b)')
    for preset in (None, *PRESETS):
        try:
            build_controller(values, preset)
        except ValueError as error:
            if preset:
                return f"parameters '{preset}.*': {error}"
            return (f"mode '{values['mode']}': {error} (the flat gains are the active mode's; "
                    f"unset at start-up or on a switch they take the '{values['mode']}.*' "
                    'preset)')
    return None


CONTROLLER_SCHEMA = Schema(_rows(), check_controller_parameters)
