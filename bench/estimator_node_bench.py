#!/usr/bin/env python3
"""
Throughput and latency of the vdi_estimator node.

Starts estimator_node in its own process (private ROS domain, DDS on localhost), publishes the
three Imu streams at --rate for --duration seconds (a body at rest with sensor noise, all three
messages of a sample stamped with the wall clock at publication), and receives the inclination.
Reports sets sent and received, the node's drops and rejections from its /diagnostics, the
latency from sample stamp to reception of the inclination (wall clock, so it includes both DDS
hops and this process's own delays), the node's latency from stamp to publication (from its
/diagnostics), and the node's CPU use. Exit code 0 when every set came back and the node dropped
and rejected nothing, 1 otherwise.

    ./vdi exec python bench/estimator_node_bench.py --rate 1000 --duration 10
"""

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu
from vdi_common.spin import spin_until
from vdi_common.testing import cpu_seconds, executable_path, stop_process
from vdi_msgs.msg import Inclination

GRAVITY = 9.81
TILT = 0.05            # rad, the body at rest
ACCEL_SIGMA = 0.035    # m/s^2, ADXL213 at 1 kHz
GYRO_SIGMA = 5.9e-3    # rad/s, ADXRS450 at 1 kHz
WARMUP_SETS = 20
MATCH_SETTLE_S = 1.0


def parse_args(argv):
    parser = argparse.ArgumentParser(
        description='Throughput and latency of vdi_estimator: publish imu/front, imu/rear and '
                    'gyro at a fixed rate, receive the inclination.')
    parser.add_argument('--rate', type=float, default=1000.0, help='sample rate, Hz (1000)')
    parser.add_argument('--duration', type=float, default=10.0, help='seconds of input (10)')
    parser.add_argument('--mode', default='closed_form', help='estimator mode (closed_form)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='a parameter of the node, e.g. -p queue_depth:=1000 (repeatable)')
    parser.add_argument('--domain', type=int, default=None,
                        help='ROS domain id (default: random in 150-230)')
    parser.add_argument('--attach', action='store_true',
                        help='use an estimator_node already running in --domain (e.g. under a '
                             'profiler) instead of starting one')
    parser.add_argument('--json', action='store_true',
                        help='print the results as one JSON line at the end')
    return parser.parse_args(argv)


def imu_messages(rng, n):
    """Return n (front, rear, gyro) Imu triples of a body at rest, with noise."""
    rest = np.array([-GRAVITY * math.sin(TILT), 0.0, GRAVITY * math.cos(TILT)])
    triples = []
    for front, rear, rate in zip(rest + ACCEL_SIGMA * rng.standard_normal((n, 3)),
                                 rest + ACCEL_SIGMA * rng.standard_normal((n, 3)),
                                 GYRO_SIGMA * rng.standard_normal(n)):
        msgs = []
        for frame, reading in (('vdi_front', front), ('vdi_rear', rear)):
            msg = Imu()
            msg.header.frame_id = frame
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
                float(v) for v in reading)
            msg.linear_acceleration_covariance[[0, 4, 8]] = ACCEL_SIGMA ** 2
            msg.orientation_covariance[0] = msg.angular_velocity_covariance[0] = -1.0
            msgs.append(msg)
        gyro = Imu()
        gyro.header.frame_id = 'vdi_gyro'
        gyro.angular_velocity.y = float(rate)
        gyro.angular_velocity_covariance[[0, 4, 8]] = GYRO_SIGMA ** 2
        gyro.orientation_covariance[0] = gyro.linear_acceleration_covariance[0] = -1.0
        msgs.append(gyro)
        triples.append(msgs)
    return triples


class Client:
    """Publishers of the three inputs, subscribers of the inclination and /diagnostics."""

    def __init__(self, context):
        self.node = Node('estimator_bench', namespace='vdi', context=context)
        self.publishers = [self.node.create_publisher(Imu, topic, 10)
                           for topic in ('imu/front', 'imu/rear', 'gyro')]
        self.latencies_ns = []
        self.received = 0
        self.diagnostics = []
        self.node.create_subscription(Inclination, 'inclination', self._on_inclination,
                                      QoSProfile(depth=100000))
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _on_inclination(self, msg):
        stamp = msg.header.stamp
        self.latencies_ns.append(time.time_ns() - stamp.sec * 1_000_000_000 - stamp.nanosec)
        self.received += 1

    def _on_diagnostics(self, array):
        self.diagnostics += [s for s in array.status if s.name.endswith('vdi_estimator')]

    def connected(self):
        return (all(p.get_subscription_count() for p in self.publishers)
                and self.node.count_publishers('inclination'))

    def publish(self, triple):
        stamp = rclpy.time.Time(nanoseconds=time.time_ns()).to_msg()
        for publisher, msg in zip(self.publishers, triple):
            msg.header.stamp = stamp
            publisher.publish(msg)

    def spin_until(self, condition, timeout):
        return spin_until(self.executor, condition, timeout)


def run(args):
    if args.attach and args.domain is None:
        raise SystemExit('--attach needs --domain')
    domain = args.domain if args.domain is not None else random.randint(150, 230)
    node = log = None
    if not args.attach:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        executable = executable_path('vdi_estimator', 'estimator_node')
        log = tempfile.NamedTemporaryFile('w+', prefix='estimator_bench_', suffix='.log',
                                          delete=False)
        node = subprocess.Popen(
            [str(executable), '--ros-args', '-p', f'mode:={args.mode}',
             *(word for param in args.param for word in ('-p', param))],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    log_name = log.name if log else 'none (attached)'
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        client = Client(context)
        if not client.spin_until(client.connected, 30.0):
            raise RuntimeError(f'estimator_node not connected within 30 s (log: {log_name})')
        # The graph shows the endpoints before both sides of each match are complete: samples
        # sent at once can be lost.
        client.spin_until(lambda: False, MATCH_SETTLE_S)
        total = int(round(args.rate * args.duration))
        triples = imu_messages(np.random.default_rng(0), WARMUP_SETS + total)
        # Warm-up: the path works end to end before anything is measured.
        for triple in triples[:WARMUP_SETS]:
            client.publish(triple)
            client.spin_until(lambda: False, 0.01)
        if not client.spin_until(lambda: client.received >= WARMUP_SETS, 10.0):
            raise RuntimeError(f'no inclination for the warm-up sets (log: {log_name})')
        client.latencies_ns.clear()
        client.received = 0
        client.diagnostics.clear()
        cpu_before = cpu_seconds(node.pid) if node else math.nan
        period = 1.0 / args.rate
        started = time.perf_counter()
        sent = 0
        while sent < total:
            due = min(total, int((time.perf_counter() - started) / period) + 1)
            while sent < due:
                client.publish(triples[WARMUP_SETS + sent])
                sent += 1
            client.executor.spin_once(
                timeout_sec=max(0.0, started + sent * period - time.perf_counter()))
        sending = time.perf_counter() - started
        client.spin_until(lambda: client.received >= total, 10.0)
        cpu = (cpu_seconds(node.pid) if node else math.nan) - cpu_before
        count = len(client.diagnostics)
        client.spin_until(lambda: len(client.diagnostics) > count, 5.0)
        reports = [{kv.key: kv.value for kv in status.values} for status in client.diagnostics]
        values = reports[-1] if reports else {}
    finally:
        context.try_shutdown()
        if node:
            stop_process(node, timeout=10.0)
    problems = {key: int(value) for key, value in values.items()
                if (' dropped ' in key or ' rejected ' in key) and value.isdigit()}
    latency = np.array(client.latencies_ns) * 1e-6
    return {
        'rate_hz': args.rate, 'duration_s': args.duration, 'mode': args.mode,
        'sent': total, 'actual_rate_hz': total / sending, 'received': client.received,
        'node_sets_published': int(values.get('sets published', -1)) - WARMUP_SETS,
        'node_drops': sum(problems.values()) if values else None,
        'node_problems': {key: n for key, n in problems.items() if n},
        'latency_ms': {name: float(np.percentile(latency, q)) if latency.size else None
                       for name, q in (('p50', 50), ('p90', 90), ('p99', 99), ('max', 100))},
        'node_publish_latency_ms': node_latency(reports),
        'node_cpu_percent': 100.0 * cpu / sending,
        'node_log': log_name,
    }


def node_latency(reports):
    """Return the node's stamp-to-publish latency: median of its 1 s p50s, worst p99 and max."""
    periods = [r for r in reports if 'latency p50 (ms)' in r]
    if not periods:
        return None
    return {'p50': float(np.median([float(r['latency p50 (ms)']) for r in periods])),
            'p99': max(float(r['latency p99 (ms)']) for r in periods),
            'max': max(float(r['latency max (ms)']) for r in periods)}


def main(argv=None):
    args = parse_args(argv)
    # SIGTERM (e.g. a test's time-out) unwinds like Ctrl-C, so that the node is stopped.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    result = run(args)
    latency = result['latency_ms']
    print(f"estimator_node bench: {result['rate_hz']:g} Hz x {result['duration_s']:g} s, "
          f"mode {result['mode']}")
    print(f"  sent {result['sent']} sets ({3 * result['sent']} Imu messages) at "
          f"{result['actual_rate_hz']:.1f} Hz; received {result['received']} inclinations; "
          f"node published {result['node_sets_published']}")
    print(f"  node drops and rejections: {result['node_drops']} {result['node_problems'] or ''}")
    if latency['p50'] is not None:
        print(f"  latency stamp -> inclination received (ms): p50 {latency['p50']:.2f}  "
              f"p90 {latency['p90']:.2f}  p99 {latency['p99']:.2f}  max {latency['max']:.2f}")
    node = result['node_publish_latency_ms']
    if node:
        print('  latency stamp -> inclination published (ms, node clock, 1 s periods): '
              f"p50 {node['p50']:.2f}  worst p99 {node['p99']:.2f}  max {node['max']:.2f}")
    lossless = result['node_drops'] == 0 and result['received'] == result['sent']
    if lossless and not args.attach:
        os.unlink(result['node_log'])
        result['node_log'] = None
    print(f"  node CPU {result['node_cpu_percent']:.0f} % of one core"
          + (f"; node log {result['node_log']}" if result['node_log'] else ''))
    if args.json:
        print(json.dumps(result))
    return 0 if lossless else 1


if __name__ == '__main__':
    sys.exit(main())
