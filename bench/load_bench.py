"""
Load benchmark of the ROS pipeline: sim -> estimator -> controller, three processes.

Per sample rate it runs the three nodes in real time for a while and reports the sample sets
published, the inclinations (as a best-effort reader sees them) and efforts produced for them,
drops (sets no effort answered), the latency from the sample stamp to the effort's reception by
a monitor process (an upper bound of the controller's publish latency), and the CPU of each node
and of the monitor. Then it runs the loop in lockstep as fast as it goes and reports sim time /
wall time. Prints figures; asserts nothing.

Run inside the environment: ./vdi exec python bench/load_bench.py --help
"""

import argparse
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
from vdi_common.testing import cpu_seconds, node_command, stop_process
from vdi_msgs.msg import EffortCommand, Inclination, PendulumState

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'vdi.yaml'
NODES = [('vdi_sim', 'sim_node', 'vdi_sim'),
         ('vdi_estimator', 'estimator_node', 'vdi_estimator'),
         ('vdi_controller', 'controller_node', 'vdi_controller')]
POLL_S = 0.005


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


def start_nodes(env, overrides, log_dir, run):
    processes = []
    for package, executable, name in NODES:
        args = node_command(package, executable, name, [CONFIG], overrides.get(executable),
                            directory=log_dir)
        log = open(pathlib.Path(log_dir, f'{run}-{executable}.log'), 'w')
        processes.append(subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT,
                                          start_new_session=True))
    return processes


def percentile(values, fraction):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def run_rate(rate_hz, duration, warmup, env, log_dir):
    """Run the real-time pipeline at rate_hz; return a dict of figures."""
    overrides = {'sim_node': {'rate_hz': float(rate_hz), 'real_time_factor': 1.0,
                              'lockstep': False, 'publish_clock': False}}
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    monitor = Monitor(context)
    processes = start_nodes(env, overrides, log_dir, f'{rate_hz:g}hz')
    try:
        monitor.poll_for(warmup)
        monitor.truth.clear()
        monitor.inclination.clear()
        cpu_start = [cpu_seconds(p.pid) for p in processes] + [time.process_time()]
        wall_start = time.monotonic()
        monitor.poll_for(duration)
        wall = time.monotonic() - wall_start
        cpu_end = [cpu_seconds(p.pid) for p in processes] + [time.process_time()]
        cpu = [(end - start) / wall for start, end in zip(cpu_start, cpu_end)]
        alive = [p.poll() is None for p in processes]
        # The samples of the window are judged; answers to its last ones may still arrive.
        window = set(monitor.truth)
        monitor.poll_for(0.5)
    finally:
        for process in processes:
            stop_process(process)
        monitor.destroy_node()
        context.try_shutdown()
    if not window:
        return {'rate': rate_hz, 'sets': 0, 'alive': alive}
    # The sim stamps sample k at epoch + k / rate: the sample indices between the first and the
    # last stamp seen are every set it published in the window.
    first, last = min(window), max(window)
    period_ns = 1e9 / rate_hz
    sets = round((last - first) / period_ns) + 1

    def index(stamps):
        return {round((s - first) / period_ns) for s in stamps if first <= s <= last}
    latencies = [latency / 1e6 for s, latency in monitor.effort_latency.items()
                 if first <= s <= last]
    return {
        'rate': rate_hz, 'sets': sets, 'expected': round(rate_hz * wall),
        'truth_missed': sets - len(index(window)),
        'inclinations': len(index(monitor.inclination)), 'efforts': len(latencies),
        'drops': sets - len(latencies), 'p50': percentile(latencies, 0.5),
        'p99': percentile(latencies, 0.99), 'max': max(latencies),
        'mean': statistics.fmean(latencies), 'cpu': cpu, 'alive': alive,
    }


def run_lockstep(sim_seconds, env, log_dir, rate_hz=100.0):
    """Run the lockstep loop as fast as it goes; return (steps, wall seconds)."""
    overrides = {
        'sim_node': {'rate_hz': rate_hz, 'real_time_factor': 0.0, 'lockstep': True,
                     'publish_clock': True},
        'estimator_node': {'use_sim_time': True},
        'controller_node': {'use_sim_time': True},
    }
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    monitor = Monitor(context)
    processes = start_nodes(env, overrides, log_dir, 'lockstep')
    try:
        monitor.poll_for(30.0, until=lambda: monitor.truth)
        start_count, start = len(monitor.truth), time.monotonic()
        target = start_count + int(sim_seconds * rate_hz)
        monitor.poll_for(10 * sim_seconds, until=lambda: len(monitor.truth) >= target)
        return len(monitor.truth) - start_count, time.monotonic() - start
    finally:
        for process in processes:
            stop_process(process)
        monitor.destroy_node()
        context.try_shutdown()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip(),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rates', type=float, nargs='*', default=[100.0, 500.0, 1000.0],
                        help='sample rates in Hz (default: 100 500 1000; none: skip)')
    parser.add_argument('--duration', type=float, default=60.0,
                        help='measured seconds per rate (default: 60)')
    parser.add_argument('--warmup', type=float, default=3.0, help='seconds before measuring')
    parser.add_argument('--lockstep-seconds', type=float, default=20.0,
                        help='sim seconds of the lockstep run, 0 to skip (default: 20)')
    args = parser.parse_args(argv)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(random.randint(150, 230)))
    log_dir = tempfile.mkdtemp(prefix='vdi-load-')
    print(f'domain {env["ROS_DOMAIN_ID"]}, node logs in {log_dir}')
    print('| rate Hz | sets | expected | inclinations | efforts | drops | p50 ms | p99 ms | '
          'max ms | CPU sim / est / ctl / monitor | truth missed by the monitor |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for rate in args.rates:
        r = run_rate(rate, args.duration, args.warmup, env, log_dir)
        if not r['sets']:
            print(f'| {rate:g} | 0 | - | - | - | - | - | - | - | - | nodes alive: {r["alive"]} |')
            continue
        cpu = ' / '.join(f'{100 * c:.0f}%' for c in r['cpu'])
        print(f'| {rate:g} | {r["sets"]} | {r["expected"]} | {r["inclinations"]} | '
              f'{r["efforts"]} | {r["drops"]} | {r["p50"]:.2f} | {r["p99"]:.2f} | '
              f'{r["max"]:.2f} | {cpu} | {r["truth_missed"]} |', flush=True)
    if args.lockstep_seconds > 0:
        steps, wall = run_lockstep(args.lockstep_seconds, env, log_dir)
        print(f'lockstep at 100 Hz: {steps} steps in {wall:.2f} s wall = {steps / wall:.0f} '
              f'steps/s = {steps / 100.0 / wall:.1f}x real time')
    return 0


if __name__ == '__main__':
    sys.exit(main())
