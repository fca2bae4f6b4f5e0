"""
The closed-loop demo: the paper's experiments through ROS, next to the pure harness.

usage: demo [torque|acceleration|upright|two-axis] [--angles DEG ...] [--duration S] [-o DIR]
            [--composed]

For each initial angle it starts the mode's system file (config/torque_demo.yaml or
config/acceleration_demo.yaml: sim, estimator and controller in lockstep on simulated time, as
fast as the loop goes) with the sim's initial_beta set, records a bag of the sensor topics, the
truth, the inclination, the effort and the controller state, and stops when the simulated time
reaches the duration. Then it writes the figures of every run (`plot`), runs the same scenario
in the pure harness (vdi_analysis.harness, with the parameters the nodes had), and prints a
table: ROS run, harness, their difference, and the paper's figures. Output in DIR (default
out/MODE). With --composed the nodes run in one process (bringup's composed layout).

two-axis (vdi-model.md section 9): config/two_axis_demo.yaml (the MuJoCo sim, estimator and
controller with axes 2) from roll 6 deg, pitch 8 deg on each base of TWO_AXIS_BASES (still, and
ship-like: surge, sway and heave sines of different periods); the table gives, per base, the
settling time into the 0.5 deg cone (tilt of z_b from the DEA, from two_axis_truth), the max and
RMS tilt after it, the peak torque per axis, and the same of the pure twin
(vdi_analysis.two_axis_harness with the nodes' parameters), and the RMS of their difference.
"""

import argparse
import contextlib
from dataclasses import replace
import math
from pathlib import Path
import shutil
import sys
import time

from ament_index_python.packages import get_package_prefix
import numpy as np
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from tqdm import tqdm
from vdi_analysis.bag import read_messages
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.parameter_files import node_parameters
from vdi_analysis.runs import load_run, summarize
from vdi_analysis.two_axis_harness import run_two_axis, TwoAxisRun
from vdi_bringup.bringup import Supervisor
from vdi_bringup.plot import write_figures
from vdi_bringup.record import DEFAULT_QUEUE, Recorder
from vdi_bringup.reference import scenario_from_system
from vdi_bringup.system import load_system
from vdi_common.spin import spin_until
from vdi_controller.parameters import controller_arguments, CONTROLLER_SCHEMA
from vdi_sim.parameters import base_profile, SIM_SCHEMA

DEMOS = {
    # demo: (system file, its parameter changes, initial angles in deg, the paper's figures,
    # what the angle is)
    'torque': ('torque_demo.yaml', {}, (7.0, 8.0, 9.0, 10.0),
               'Figs 4-5: into +-0.5 deg "in relatively quick time", torque about -600..+800 N m',
               'theta0'),
    'acceleration': ('acceleration_demo.yaml', {}, (15.0, 20.0, 25.0, 30.0),
                     'Figs 6-8: beta 26-44 deg, F_C 0..1800 N, a_h about -5 -> 30 -> positive',
                     'beta0'),
    # The postural throttle bringing the body upright (beta -> 0, the base stops accelerating).
    'upright': ('acceleration_demo.yaml', {'vdi_controller': {'acceleration_target': 'upright'}},
                (10.0, 20.0, 30.0), 'no figure (the paper shows the DEA target only)', 'beta0'),
}
# The sensor topics too, so that a run can be replayed (`play`) into a live estimator or run
# through the estimator offline (`reprocess`).
SENSORS_AND_TRUTH = {
    '/vdi/imu/front': 'sensor_msgs/msg/Imu',
    '/vdi/imu/rear': 'sensor_msgs/msg/Imu',
    '/vdi/gyro': 'sensor_msgs/msg/Imu',
    '/vdi/truth': 'vdi_msgs/msg/PendulumState',
}
RECORDED = {
    **SENSORS_AND_TRUTH,
    '/vdi/inclination': 'vdi_msgs/msg/Inclination',
    '/vdi/effort': 'vdi_msgs/msg/EffortCommand',
    '/vdi/controller/state': 'vdi_msgs/msg/ControllerState',
}
# Subscribers each topic has once every node and the recorder are in the graph.
SENSORS_AND_TRUTH_SUBSCRIBERS = {
    '/vdi/imu/front': 2, '/vdi/imu/rear': 2, '/vdi/gyro': 2, '/vdi/truth': 1}
EXPECTED_SUBSCRIBERS = {
    **SENSORS_AND_TRUTH_SUBSCRIBERS,
    '/vdi/inclination': 2, '/vdi/effort': 3, '/vdi/controller/state': 1,
}
TWO_AXIS = 'two-axis'
TWO_AXIS_SYSTEM = 'two_axis_demo.yaml'
# The bases of the two-axis demo: sim parameter changes. ship: surge, sway and heave sines.
TWO_AXIS_BASES = {
    'still': {},
    'ship': {'base_profile': 'sine', 'base_amplitude': 1.5, 'base_period': 5.0,
             'sway_amplitude': 1.0, 'sway_period': 7.0, 'heave_amplitude': 1.0,
             'heave_period': 4.0},
}
TWO_AXIS_SETTLE = 2.5   # s: the acceptance time of issue 15, from which max and RMS tilt count
TWO_AXIS_RECORDED = {
    **SENSORS_AND_TRUTH,
    '/vdi/imu/left': 'sensor_msgs/msg/Imu',
    '/vdi/two_axis_truth': 'vdi_msgs/msg/TwoAxisInclination',
    '/vdi/two_axis_inclination': 'vdi_msgs/msg/TwoAxisInclination',
    '/vdi/two_axis_effort': 'vdi_msgs/msg/TwoAxisEffort',
}
TWO_AXIS_EXPECTED_SUBSCRIBERS = {
    **SENSORS_AND_TRUTH_SUBSCRIBERS,
    '/vdi/imu/left': 2, '/vdi/two_axis_truth': 1, '/vdi/two_axis_inclination': 2,
    '/vdi/two_axis_effort': 2,
}
# Time for the other processes' views of the graph to catch up with the demo's own.
DISCOVERY_SETTLE = 1.0
STARTUP_TIMEOUT = 60.0
WALL_TIMEOUT_FACTOR = 20.0   # wall seconds per simulated second before a run is given up


def config_dir():
    """Return the config/ folder installed with vdi_bringup (the workspace's config/)."""
    return Path(get_package_prefix('vdi_bringup'), 'share', 'vdi_bringup', 'config')


class DemoWatch(Node):
    """Watch the graph and the simulated time (/clock); unpause the sim."""

    def __init__(self, context, expected_subscribers):
        super().__init__('vdi_demo_watch', namespace='vdi', context=context)
        self.expected_subscribers = expected_subscribers
        self.now = 0.0
        self.create_subscription(Clock, '/clock', self._on_clock, qos_profile_sensor_data)
        self._set_parameters = self.create_client(SetParameters, 'vdi_sim/set_parameters')

    def _on_clock(self, message):
        self.now = message.clock.sec + 1e-9 * message.clock.nanosec

    def everyone_discovered(self):
        return all(self.count_subscribers(topic) >= count
                   for topic, count in self.expected_subscribers.items())

    def unpause_sim(self):
        request = SetParameters.Request(
            parameters=[Parameter('paused', value=False).to_parameter_msg()])
        return self._set_parameters.call_async(request)


def record_options(bag, recorded=RECORDED):
    """Return the options of `record` that subscribe to the demo's topics from the start."""
    return argparse.Namespace(all=False, topics=[], types=list(recorded.items()),
                              output=bag, duration=None, queue=DEFAULT_QUEUE)


def run_through_ros(system, bag, duration, label, log, recorded=RECORDED,
                    expected_subscribers=EXPECTED_SUBSCRIBERS):
    """Run the system until the simulated time reaches duration, recording bag; return ok."""
    context = Context()
    rclpy.init(context=context)
    with contextlib.redirect_stdout(log):
        recorder = Recorder(context, record_options(bag, recorded))
    watch = DemoWatch(context, expected_subscribers)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(watch)
    try:
        with Supervisor(system, output=log) as supervisor:
            # The sim starts paused: no sample may go by before everyone is matched.
            if not (supervisor.wait_until_up(STARTUP_TIMEOUT) and spin_until(
                    executor, lambda: watch.everyone_discovered() and recorder.matched(),
                    STARTUP_TIMEOUT)):
                print(f'{label}: the nodes did not come up (log: {log.name})')
                return False
            spin_until(executor, lambda: False, DISCOVERY_SETTLE)
            unpaused = watch.unpause_sim()
            if not spin_until(executor, unpaused.done, STARTUP_TIMEOUT) or \
                    not unpaused.result().results[0].successful:
                print(f'{label}: could not unpause the sim (log: {log.name})')
                return False
            deadline = time.monotonic() + WALL_TIMEOUT_FACTOR * duration
            # A bar on a terminal only: in a pipe or a log it would be noise.
            with tqdm(total=duration, desc=label, unit='sim s', leave=False,
                      bar_format='{desc}: {n:.1f}/{total:g} {unit} [{elapsed}<{remaining}]',
                      disable=None) as progress:
                # Until the sample after `duration`: the loop has answered the one at it, so its
                # messages reached the recorder (its bag ends with a complete run).
                while watch.now <= duration:
                    executor.spin_once(timeout_sec=0.1)
                    progress.update(min(watch.now, duration) - progress.n)
                    if supervisor.poll() is not None or time.monotonic() > deadline:
                        print(f'{label}: stopped early (log: {log.name})')
                        return False
            print(f'{label}: simulated {duration:g} s, done')
        # Alone in an executor, so that only the bag's own callbacks count as traffic.
        executor.remove_node(recorder)
        draining = SingleThreadedExecutor(context=context)
        draining.add_node(recorder)
        recorder.drain(draining)
        return True
    finally:
        with contextlib.redirect_stdout(log):
            recorder.close()
        recorder.destroy_node()
        watch.destroy_node()
        context.try_shutdown()


def ros_series(run, regulated):
    """Return (t, angle, effort, fell) of a recorded run; t from the first sample."""
    truth = run['truth']
    effort = run['effort']['effort'] if 'effort' in run else np.array([])
    return truth['t'], truth[regulated], effort, bool(np.any(truth['fallen']))


def difference_rms(run, reference, regulated):
    """Return the RMS of ROS minus harness of the regulated angle, samples matched by time."""
    t, angle = run['truth']['t'], run['truth'][regulated]
    index = np.rint(t * reference.scenario.rate_hz).astype(int)
    inside = index < len(reference.t)
    delta = angle[inside] - reference.truth[regulated][index[inside]]
    return float(np.sqrt(np.mean(delta ** 2)))


def end_state(run):
    """Return the ROS run's θ and β means over its last second and its effort range (text)."""
    truth, effort = run['truth'], run['effort']['effort']
    last = truth['t'] >= truth['t'][-1] - 1.0
    theta, beta = (math.degrees(float(np.mean(truth[name][last]))) for name in ('theta', 'beta'))
    return f'{theta:6.2f} | {beta:6.2f} | {effort.min():7.1f} .. {effort.max():7.1f}'


def format_row(label, ros, harness, difference, run):
    def summary(s):
        settle = f'{s.settle_time:5.2f}' if math.isfinite(s.settle_time) else '    -'
        rms = '    -' if math.isnan(s.steady_rms) else f'{math.degrees(s.steady_rms):5.3f}'
        return f'{settle} | {rms} | {s.peak_effort:7.1f} | {"yes" if s.fell else "no "}'
    return (f'| {label} | {summary(ros)} | {summary(harness)} | '
            f'{math.degrees(difference):.4f} | {end_state(run)} |')


def two_axis_twin(system, duration):
    """Return the pure two-axis run (TwoAxisRun) of the system's sim and controller parameters."""
    def parameters(name):
        spec = system.node(name)
        return node_parameters(spec.parameter_files, f'/vdi/{name}', spec.parameter_overrides)
    sim = SIM_SCHEMA.resolve(parameters('vdi_sim'))
    _, gains = controller_arguments(CONTROLLER_SCHEMA.resolve(parameters('vdi_controller')))
    return run_two_axis(roll=sim['initial_roll'], pitch=sim['initial_beta'], duration=duration,
                        rate_hz=sim['rate_hz'], substeps=sim['substeps'],
                        profile=base_profile(sim), seed=sim['seed'],
                        model_file=sim['model_file'] or None, controller_arguments=gains)


def two_axis_series(bag):
    """Return the TwoAxisRun of a two-axis bag (truth, estimates and torques by stamp)."""
    rows = {'truth': {}, 'estimate': {}, 'effort': {}}
    topics = {'/vdi/two_axis_truth': 'truth', '/vdi/two_axis_inclination': 'estimate',
              '/vdi/two_axis_effort': 'effort', '/vdi/truth': 'fallen'}
    fell = False
    for topic, _, _, msg in read_messages(bag, topics):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        kind = topics[topic]
        if kind == 'fallen':
            fell = fell or bool(msg.fallen)
        elif kind == 'effort':
            rows['effort'][stamp] = (msg.roll, msg.pitch)
        else:
            rows[kind][stamp] = (math.acos(min(1.0, msg.dea.z)), msg.roll, msg.pitch)
    stamps = sorted(rows['truth'])
    truth = np.array([rows['truth'][s] for s in stamps])
    estimate = np.array([rows['estimate'].get(s, (math.nan,) * 3) for s in stamps])
    effort = np.array([rows['effort'].get(s, (math.nan, math.nan)) for s in stamps])
    return TwoAxisRun((np.array(stamps) - stamps[0]) * 1e-9, *truth.T, estimate[:, 1],
                      estimate[:, 2], effort, fell)


def cone_summary(run):
    """Return settle s, max and RMS tilt from TWO_AXIS_SETTLE s on (deg), peak torques, fell."""
    settle = run.settling_time()
    peaks = np.nanmax(np.abs(run.effort), axis=0)
    after = np.degrees(run.tilt[run.t >= TWO_AXIS_SETTLE])
    return (f"{'    -' if math.isinf(settle) else f'{settle:5.2f}'} | {after.max():5.3f} | "
            f'{math.sqrt(np.mean(after ** 2)):5.3f} | {peaks[0]:6.1f} | {peaks[1]:6.1f} | '
            f'{"yes" if run.fell else "no "}')


def write_two_axis_figure(series, output):
    """Write roll, pitch (truth and estimate) and the torques of every base; return the path."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    figure, (angles, torques) = pyplot.subplots(2, 1, sharex=True, figsize=(9, 7))
    for base, run in series.items():
        for axis, style in (('roll', '-'), ('pitch', '--')):
            angles.plot(run.t, np.degrees(getattr(run, axis)), style, label=f'{base} {axis}')
            angles.plot(run.t, np.degrees(getattr(run, f'{axis}_estimate')), style, alpha=0.4,
                        linewidth=0.8, label=f'{base} {axis} estimate')
        torques.plot(run.t, run.effort[:, 0], '-', label=f'{base} roll torque')
        torques.plot(run.t, run.effort[:, 1], '--', label=f'{base} pitch torque')
    angles.set_ylabel('angle to the DEA, deg')
    torques.set_ylabel('torque, N m')
    torques.set_xlabel('t, s')
    for ax in (angles, torques):
        ax.grid(True)
        ax.legend(fontsize=7, ncol=2)
    figure.suptitle('two-axis balance from roll 6 deg, pitch 8 deg (ROS, MuJoCo plant)')
    path = output / 'two_axis.png'
    figure.savefig(path, dpi=100)
    pyplot.close(figure)
    return path


def main_two_axis(options):
    """Run the two-axis demo on each base; write bags, a figure and the table."""
    output = options.output or Path('out') / TWO_AXIS
    output.mkdir(parents=True, exist_ok=True)
    base_system = replace(load_system(config_dir() / TWO_AXIS_SYSTEM), composed=options.composed)
    rows, series, started = [], {}, time.monotonic()
    for base, changes in TWO_AXIS_BASES.items():
        label = f'two-axis, {base} base'
        system = base_system.with_parameters({'vdi_sim': dict(changes, paused=True)})
        twin = two_axis_twin(system, options.duration)
        bag = output / base
        shutil.rmtree(bag, ignore_errors=True)
        with open(output / f'{base}.log', 'w') as log:
            if not run_through_ros(system, bag, options.duration, label, log,
                                   TWO_AXIS_RECORDED, TWO_AXIS_EXPECTED_SUBSCRIBERS):
                return 1
        run = series[base] = two_axis_series(bag)
        matched = min(run.t.size, twin.t.size)
        difference = math.degrees(math.sqrt(np.mean(
            (run.tilt[:matched] - twin.tilt[:matched]) ** 2)))
        rows.append(f'| {base} | {cone_summary(run)} | {cone_summary(twin)} | '
                    f'{difference:.2e} |')
    figure = write_two_axis_figure(series, output)
    table = '\n'.join([
        f'two-axis balance from roll 6 deg, pitch 8 deg, {options.duration:g} s simulated per '
        'run (settle: the tilt of z_b from the DEA into the 0.5 deg cone and staying; max and '
        f'RMS tilt from {TWO_AXIS_SETTLE:g} s on; peak |torque| per axis)',
        '',
        '| base | ROS settle s | max tilt deg | RMS tilt deg | peak roll N m | peak pitch N m | '
        'fell | harness settle s | max deg | RMS deg | peak roll | peak pitch | fell | '
        'ROS - harness tilt RMS deg |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|',
        *rows, '', 'Acceptance (issue 15): into the 0.5 deg cone within 2.5 s and staying.'])
    (output / 'results.md').write_text(table + '\n')
    print('\n' + table)
    print(f'\nbags and logs: {output}/   table: {output / "results.md"}   figure: {figure}')
    print(f'wall time: {time.monotonic() - started:.1f} s')
    return 0


def parse_arguments(argv):
    parser = argparse.ArgumentParser(
        prog='demo', description="Run the paper's closed-loop experiments through ROS "
        '(lockstep, faster than real time), record a bag per run, write figures and a table '
        'next to the pure harness and the paper.')
    parser.add_argument('mode', nargs='?', default='torque', choices=(*DEMOS, TWO_AXIS))
    parser.add_argument('--angles', type=float, nargs='+', metavar='DEG',
                        help="initial angles in degrees (default: the paper's; two-axis: "
                        'roll 6, pitch 8 from its system file)')
    parser.add_argument('--duration', type=float, default=10.0, metavar='S',
                        help='simulated seconds per run (default: 10)')
    parser.add_argument('-o', '--output', type=Path, metavar='DIR',
                        help='output folder (default: out/MODE); its runs are replaced')
    parser.add_argument('--composed', action='store_true',
                        help='run the nodes in one process on one executor')
    return parser.parse_args(argv)


def main(argv=None):
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    if options.mode == TWO_AXIS:
        return main_two_axis(options)
    system_file, changes, default_angles, paper, angle_name = DEMOS[options.mode]
    angles = options.angles or default_angles
    output = options.output or Path('out') / options.mode
    output.mkdir(parents=True, exist_ok=True)
    base_system = replace(load_system(config_dir() / system_file).with_parameters(changes),
                          composed=options.composed)
    regulated = estimator_mode = None
    rows, runs, started = [], [], time.monotonic()
    for angle in angles:
        label = f'{options.mode} {angle_name} = {angle:g} deg'
        system = base_system.with_parameters(
            {'vdi_sim': {'initial_beta': math.radians(angle), 'paused': True}})
        reference = run_closed_loop(scenario_from_system(system, options.duration))
        regulated = reference.scenario.regulated
        estimator_mode = reference.scenario.estimator_mode
        bag = output / f'{angle:g}deg'
        shutil.rmtree(bag, ignore_errors=True)
        with open(output / f'{angle:g}deg.log', 'w') as log:
            if not run_through_ros(system, bag, options.duration, label, log):
                return 1
        run = load_run(bag, name=f'{angle_name} {angle:g} deg')
        runs.append(run)
        ros = summarize('ros', *ros_series(run, regulated), effort_unit=run.effort_unit)
        harness = summarize('harness', reference.t, reference.truth[regulated],
                            reference.effort, reference.fell)
        rows.append(format_row(f'{angle:g}', ros, harness,
                               difference_rms(run, reference, regulated), run))
    figures = write_figures(runs, output, options.mode)
    unit = runs[0].effort_unit
    table = '\n'.join([
        f'{options.mode} mode, {estimator_mode} estimator, {options.duration:g} s simulated per '
        'run, regulated angle: '
        f'{regulated} (settle: into +-0.5 deg and stays; RMS after settling; ROS end: means '
        'over the last second)',
        '',
        f'| {angle_name} deg | ROS settle s | RMS deg | peak |effort| {unit} | fell | '
        f'harness settle s | RMS deg | peak | fell | ROS - harness RMS deg | '
        f'ROS end theta deg | beta deg | effort min .. max {unit} |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|',
        *rows, '', f'Paper: {paper}.'])
    (output / 'results.md').write_text(table + '\n')
    print('\n' + table)
    print(f'\nbags and logs: {output}/   table: {output / "results.md"}')
    print('figures: ' + ', '.join(str(path) for path in figures))
    print(f'wall time: {time.monotonic() - started:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
