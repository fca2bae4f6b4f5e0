"""
Load benchmark of the ROS pipeline sim -> estimator -> controller, in each node layout.

Layouts: `separate`, the three vdi nodes in three processes; `composed`, the three in one process
on one executor (vdi_bringup's `container`, given the spec `bringup --composed` writes); and
`bare` / `bare composed`, the same shapes (three processes, one) in bare rclpy
(bench/bare_pipeline.py): the floor each vdi layout can approach. Per layout and sample rate it
runs the pipeline in real time for a while and reports the sample sets published, the inclinations
(as a best-effort reader sees them) and efforts produced for them, drops (sets no effort
answered), the latency from the sample stamp to the effort's reception by a monitor process (an
upper bound of the controller's publish latency), the CPU of each process and of the monitor, and
each process's executor waits per sample set (bench/wait_count.py). Then it runs each vdi layout's
loop in lockstep as fast as it goes and reports sim time / wall time. Prints figures; asserts
nothing.

The ROS domain is ROS_DOMAIN_ID's if set (`vdi exec` sets one), else a random one in 150-230.
Run inside the environment: ./vdi exec python bench/load_bench.py --help
"""

import argparse
import math
import os
import pathlib
import random
import statistics
import struct
import subprocess
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from vdi_bringup.container import write_spec
from vdi_common.testing import cpu_seconds, executable_path, node_command, stop_process
from vdi_msgs.msg import EffortCommand, Inclination, PendulumState
from wait_count import read_count

BENCH = pathlib.Path(__file__).resolve().parent
CONFIG = BENCH.parent / 'config' / 'vdi.yaml'
NODES = [('vdi_sim', 'sim_node', 'vdi_sim'),
         ('vdi_estimator', 'estimator_node', 'vdi_estimator'),
         ('vdi_controller', 'controller_node', 'vdi_controller')]
POLL_S = 0.005
# The bare-rclpy reference of each vdi layout: three processes, or one.
BARE = {'separate': 'bare', 'composed': 'bare composed'}
START_TIMEOUT = 30.0   # s for the first sample to appear


def stamp_ns(raw):
    """Return header.stamp in ns from a CDR (little-endian) message starting with a Header."""
    seconds, nanoseconds = struct.unpack_from('<iI', raw, 4)
    return seconds * 1_000_000_000 + nanoseconds


class Monitor(Node):
    """
    Record the stamps of truth, inclination and effort, and when each effort arrived.

    The monitor must tax the pipeline as little as it can: it is never spun (an executor pass
    costs about 150 us here, three per sample set at 1 kHz would take a core), but polls its
    readers every POLL_S, and takes an effort's arrival time from the middleware's receive
    timestamp. Truth and inclination are read best effort, as a user would watch them: a
    reliable reader makes every publish of the node it watches costlier. The sets published
    are counted from the stamps' grid, so what the monitor misses is not taken for a drop.
    """

    def __init__(self, context):
        super().__init__('vdi_load_monitor', context=context)
        watched = QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT,
                             history=HistoryPolicy.KEEP_LAST)
        answered = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                              history=HistoryPolicy.KEEP_LAST)
        self.truth, self.inclination, self.effort_latency = set(), set(), {}
        unused = lambda raw: None   # noqa: E731 (polled, never called back)
        self._readers = [
            (self.create_subscription(PendulumState, '/vdi/truth', unused, watched, raw=True),
             self._on_truth),
            (self.create_subscription(Inclination, '/vdi/inclination', unused, watched,
                                      raw=True), self._on_inclination),
            (self.create_subscription(EffortCommand, '/vdi/effort', unused, answered,
                                      raw=True), self._on_effort)]

    def poll_for(self, seconds, until=None):
        """Take what the readers hold, every POLL_S, for seconds or until until() is true."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not (until and until()):
            for subscription, record in self._readers:
                with subscription.handle:
                    while (taken := subscription.handle.take_message(
                            subscription.msg_type, True)) is not None:
                        record(*taken)
            time.sleep(POLL_S)

    def _on_truth(self, raw, info):
        self.truth.add(stamp_ns(raw))

    def _on_inclination(self, raw, info):
        self.inclination.add(stamp_ns(raw))

    def _on_effort(self, raw, info):
        stamp = stamp_ns(raw)
        self.effort_latency[stamp] = info['received_timestamp'] - stamp


class Pipeline:
    """The processes of one layout, each started under bench/wait_count.py, stopped by PID."""

    def __init__(self, layout, env, overrides, log_dir, run):
        self.log_dir = pathlib.Path(log_dir)
        self.run = f'{layout}-{run}'
        commands = {}
        if layout.startswith('bare'):
            rate_hz = f"{overrides['sim_node']['rate_hz']:g}"
            roles = ((('composed', [rate_hz]),) if layout == BARE['composed'] else
                     (('sim', [rate_hz]), ('estimator', []), ('controller', [])))
            for role, extra in roles:
                commands[role] = [str(BENCH / 'bare_pipeline.py'), role] + extra
        else:
            node_commands = {executable: node_command(package, executable, name, [CONFIG],
                                                      overrides.get(executable),
                                                      directory=log_dir)
                             for package, executable, name in NODES}
            if layout == 'separate':
                commands = {executable.split('_')[0]: command
                            for executable, command in node_commands.items()}
            else:
                # The spec `bringup --composed` writes.
                spec_path = self.log_dir / f'{self.run}-composed.json'
                write_spec(spec_path, [(*node, node_commands[node[1]]) for node in NODES])
                commands['container'] = [str(executable_path('vdi_bringup', 'container')),
                                         str(spec_path)]
        self.names = list(commands)
        self.count_paths = [self.log_dir / f'{self.run}-{name}.waits' for name in self.names]
        self.processes, self._logs = [], []
        for name, count_path in zip(self.names, self.count_paths):
            self._logs.append(open(self.log_dir / f'{self.run}-{name}.log', 'w'))
            self.processes.append(subprocess.Popen(
                [sys.executable, str(BENCH / 'wait_count.py'), str(count_path)]
                + commands[name], env=env, stdout=self._logs[-1], stderr=subprocess.STDOUT,
                start_new_session=True))

    def cpu_seconds(self):
        return [cpu_seconds(p.pid) for p in self.processes]

    def waits(self):
        return [read_count(path) for path in self.count_paths]

    def alive(self):
        return [p.poll() is None for p in self.processes]

    def stop(self):
        for process, log in zip(self.processes, self._logs):
            stop_process(process)
            log.close()


def percentile(values, fraction):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def run_rate(layout, rate_hz, duration, warmup, env, log_dir):
    """Run the real-time pipeline of layout at rate_hz; return a dict of figures."""
    overrides = {'sim_node': {'rate_hz': float(rate_hz), 'real_time_factor': 1.0,
                              'lockstep': False, 'publish_clock': False}}
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    monitor = Monitor(context)
    pipeline = Pipeline(layout, env, overrides, log_dir, f'{rate_hz:g}hz')
    try:
        # The warm-up starts with the first sample: the nodes start in a few seconds, unevenly.
        monitor.poll_for(START_TIMEOUT, until=lambda: monitor.truth)
        monitor.poll_for(warmup)
        monitor.truth.clear()
        monitor.inclination.clear()
        waits_start = pipeline.waits()
        cpu_start = pipeline.cpu_seconds() + [time.process_time()]
        wall_start = time.monotonic()
        monitor.poll_for(duration)
        wall = time.monotonic() - wall_start
        cpu_end = pipeline.cpu_seconds() + [time.process_time()]
        waits = [end - start for start, end in zip(waits_start, pipeline.waits())]
        cpu = [(end - start) / wall for start, end in zip(cpu_start, cpu_end)]
        alive = pipeline.alive()
        # The samples of the window are judged; answers to its last ones may still arrive.
        window = set(monitor.truth)
        monitor.poll_for(0.5)
    finally:
        pipeline.stop()
        monitor.destroy_node()
        context.try_shutdown()
    figures = {'layout': layout, 'rate': rate_hz, 'names': pipeline.names, 'alive': alive}
    if not window:
        return dict(figures, sets=0)
    # The sim stamps sample k at epoch + k / rate: the sample indices between the first and the
    # last stamp seen are every set it published in the window.
    first, last = min(window), max(window)
    period_ns = 1e9 / rate_hz
    sets = round((last - first) / period_ns) + 1

    def index(stamps):
        return {round((s - first) / period_ns) for s in stamps if first <= s <= last}
    latencies = [latency / 1e6 for s, latency in monitor.effort_latency.items()
                 if first <= s <= last]
    spread = latencies or [math.nan]   # no effort at all: the row still prints
    # By grid index: a sim that restarts its schedule after a stall stamps off the grid.
    answered = index(monitor.effort_latency)
    return dict(
        figures, sets=sets, expected=round(rate_hz * wall),
        truth_missed=sets - len(index(window)),
        inclinations=len(index(monitor.inclination)), efforts=len(answered),
        drops=sets - len(answered), p50=percentile(spread, 0.5),
        p99=percentile(spread, 0.99), max=max(spread), mean=statistics.fmean(spread), cpu=cpu,
        waits_per_set=[count / sets for count in waits])


def run_lockstep(layout, sim_seconds, env, log_dir, rate_hz=100.0):
    """Run the lockstep loop of a vdi layout as fast as it goes; return (steps, wall seconds)."""
    overrides = {
        'sim_node': {'rate_hz': rate_hz, 'real_time_factor': 0.0, 'lockstep': True,
                     'publish_clock': True},
        'estimator_node': {'use_sim_time': True},
        'controller_node': {'use_sim_time': True},
    }
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    monitor = Monitor(context)
    pipeline = Pipeline(layout, env, overrides, log_dir, 'lockstep')
    try:
        monitor.poll_for(START_TIMEOUT, until=lambda: monitor.truth)
        start_count, start = len(monitor.truth), time.monotonic()
        target = start_count + int(sim_seconds * rate_hz)
        monitor.poll_for(10 * sim_seconds, until=lambda: len(monitor.truth) >= target)
        return len(monitor.truth) - start_count, time.monotonic() - start
    finally:
        pipeline.stop()
        monitor.destroy_node()
        context.try_shutdown()


def table_row(r):
    """Return the markdown row of a run_rate result."""
    head = f'| {r["layout"]} | {r["rate"]:g} |'
    processes = ' / '.join(r['names'])
    if not r['sets']:
        return f'{head} 0 |' + ' - |' * 10 + f' {processes} alive: {r["alive"]} |'
    cpu = ' / '.join(f'{100 * c:.0f}%' for c in r['cpu'])
    waits = ' / '.join(f'{w:.1f}' for w in r['waits_per_set'])
    return (f'{head} {r["sets"]} | {r["expected"]} | {r["inclinations"]} | {r["efforts"]} | '
            f'{r["drops"]} | {r["p50"]:.2f} | {r["p99"]:.2f} | {r["max"]:.2f} | '
            f'{processes} / monitor | {cpu} | {waits} | {r["truth_missed"]} |')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip(),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rates', type=float, nargs='*', default=[100.0, 500.0, 1000.0],
                        help='sample rates in Hz (default: 100 500 1000; none: skip)')
    parser.add_argument('--duration', type=float, default=60.0,
                        help='measured seconds per rate (default: 60)')
    parser.add_argument('--warmup', type=float, default=3.0,
                        help='seconds from the first sample to the measurement (default: 3)')
    parser.add_argument('--lockstep-seconds', type=float, default=20.0,
                        help='sim seconds of each lockstep run, 0 to skip (default: 20)')
    parser.add_argument('--layout', choices=('separate', 'composed', 'both'), default='both',
                        help='the vdi node layouts to run (default: both)')
    parser.add_argument('--no-bare', action='store_true',
                        help='skip the bare-rclpy reference pipelines')
    args = parser.parse_args(argv)
    layouts = ['separate', 'composed'] if args.layout == 'both' else [args.layout]
    domain = os.environ.get('ROS_DOMAIN_ID') or str(random.randint(150, 230))
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=domain)
    log_dir = tempfile.mkdtemp(prefix='vdi-load-')
    print(f'domain {env["ROS_DOMAIN_ID"]}, node logs in {log_dir}')
    print('| layout | rate Hz | sets | expected | inclinations | efforts | drops | p50 ms | '
          'p99 ms | max ms | processes | CPU | waits per set | truth missed by the monitor |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
    references = [] if args.no_bare else [BARE[layout] for layout in layouts]
    for layout in layouts + references:
        for rate in args.rates:
            print(table_row(run_rate(layout, rate, args.duration, args.warmup, env, log_dir)),
                  flush=True)
    if args.lockstep_seconds > 0:
        for layout in layouts:
            steps, wall = run_lockstep(layout, args.lockstep_seconds, env, log_dir)
            print(f'lockstep at 100 Hz, {layout}: {steps} steps in {wall:.2f} s wall = '
                  f'{steps / wall:.0f} steps/s = {steps / 100.0 / wall:.1f}x real time',
                  flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
