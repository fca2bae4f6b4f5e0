"""
The closed-loop demo: the paper's experiments through ROS, next to the pure harness.

usage: demo [torque|acceleration|upright] [--angles DEG ...] [--duration S] [-o DIR]
            [--composed]

For each initial angle it starts the mode's system file (config/torque_demo.yaml or
config/acceleration_demo.yaml: sim, estimator and controller in lockstep on simulated time, as
fast as the loop goes) with the sim's initial_beta set, records a bag of the sensor topics, the
truth, the inclination, the effort and the controller state, and stops when the simulated time
reaches the duration. Then it writes the figures of every run (`plot`), runs the same scenario
in the pure harness (vdi_analysis.harness, with the parameters the nodes had), and prints a
table: ROS run, harness, their difference, and the paper's figures. Output in DIR (default
out/MODE). With --composed the three nodes run in one process (bringup's composed layout).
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
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.runs import load_run, summarize
from vdi_bringup.bringup import Supervisor
from vdi_bringup.plot import write_figures
from vdi_bringup.record import DEFAULT_QUEUE, Recorder
from vdi_bringup.reference import scenario_from_system
from vdi_bringup.system import load_system
from vdi_common.spin import spin_until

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
RECORDED = {
    '/vdi/imu/front': 'sensor_msgs/msg/Imu',
    '/vdi/imu/rear': 'sensor_msgs/msg/Imu',
    '/vdi/gyro': 'sensor_msgs/msg/Imu',
    '/vdi/truth': 'vdi_msgs/msg/PendulumState',
    '/vdi/inclination': 'vdi_msgs/msg/Inclination',
    '/vdi/effort': 'vdi_msgs/msg/EffortCommand',
    '/vdi/controller/state': 'vdi_msgs/msg/ControllerState',
}
# Subscribers each topic has once every node and the recorder are in the graph.
EXPECTED_SUBSCRIBERS = {
    '/vdi/imu/front': 2, '/vdi/imu/rear': 2, '/vdi/gyro': 2, '/vdi/truth': 1,
    '/vdi/inclination': 2, '/vdi/effort': 2, '/vdi/controller/state': 1,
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

    def __init__(self, context):
        super().__init__('vdi_demo_watch', namespace='vdi', context=context)
        self.now = 0.0
        self.create_subscription(Clock, '/clock', self._on_clock, qos_profile_sensor_data)
        self._set_parameters = self.create_client(SetParameters, 'vdi_sim/set_parameters')

    def _on_clock(self, message):
        self.now = message.clock.sec + 1e-9 * message.clock.nanosec

    def everyone_discovered(self):
        return all(self.count_subscribers(topic) >= count
                   for topic, count in EXPECTED_SUBSCRIBERS.items())

    def unpause_sim(self):
        request = SetParameters.Request(
            parameters=[Parameter('paused', value=False).to_parameter_msg()])
        return self._set_parameters.call_async(request)


def record_options(bag):
    """Return the options of `record` that subscribe to the demo's topics from the start."""
    return argparse.Namespace(all=False, topics=[], types=list(RECORDED.items()),
                              output=bag, duration=None, queue=DEFAULT_QUEUE)


def run_through_ros(system, bag, duration, label, log):
    """Run the system until the simulated time reaches duration, recording bag; return ok."""
    context = Context()
    rclpy.init(context=context)
    with contextlib.redirect_stdout(log):
        recorder = Recorder(context, record_options(bag))
    watch = DemoWatch(context)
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
                while watch.now < duration:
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


def parse_arguments(argv):
    parser = argparse.ArgumentParser(
        prog='demo', description="Run the paper's closed-loop experiments through ROS "
        '(lockstep, faster than real time), record a bag per run, write figures and a table '
        'next to the pure harness and the paper.')
    parser.add_argument('mode', nargs='?', default='torque', choices=tuple(DEMOS))
    parser.add_argument('--angles', type=float, nargs='+', metavar='DEG',
                        help="initial angles in degrees (default: the paper's)")
    parser.add_argument('--duration', type=float, default=10.0, metavar='S',
                        help='simulated seconds per run (default: 10)')
    parser.add_argument('-o', '--output', type=Path, metavar='DIR',
                        help='output folder (default: out/MODE); its runs are replaced')
    parser.add_argument('--composed', action='store_true',
                        help='run the nodes in one process on one executor')
    return parser.parse_args(argv)


def main(argv=None):
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    system_file, changes, default_angles, paper, angle_name = DEMOS[options.mode]
    angles = options.angles or default_angles
    output = options.output or Path('out') / options.mode
    output.mkdir(parents=True, exist_ok=True)
    base_system = replace(load_system(config_dir() / system_file).with_parameters(changes),
                          composed=options.composed)
    regulated = None
    rows, runs, started = [], [], time.monotonic()
    for angle in angles:
        label = f'{options.mode} {angle_name} = {angle:g} deg'
        system = base_system.with_parameters(
            {'vdi_sim': {'initial_beta': math.radians(angle), 'paused': True}})
        reference = run_closed_loop(scenario_from_system(system, options.duration))
        regulated = reference.scenario.regulated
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
        f'{options.mode} mode, {options.duration:g} s simulated per run, regulated angle: '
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
