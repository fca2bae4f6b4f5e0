#!/usr/bin/env python3
"""
Benchmark of the vdi_sim node: lockstep steps/s and paced real-time publishing.

Starts the installed sim_node as a child process on a private ROS domain (DDS on localhost) and
measures it from this process:

- lockstep: real_time_factor 0, lockstep true; a trivial responder here answers every truth
  with an effort. Prints steps/s (the round trip through two processes).
- paced: rate_hz (default 1000) at real_time_factor 1 for a duration; counts the truth samples
  (with --all-topics also the three sensor topics), losses, the latency now - stamp, the sim's
  own rate and overruns from /diagnostics, and its CPU share. A Python listener of all four
  topics at 1 kHz needs most of a core itself: on a loaded machine it measures itself.

Run it in the workspace environment:  ./vdi exec python bench/sim_bench.py [--help]
"""

import argparse
import os
import random
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu
from vdi_common.spin import spin_until
from vdi_common.testing import cpu_seconds, executable_path, stop_process
from vdi_msgs.msg import EffortCommand, PendulumState

NANOSECONDS = 1_000_000_000
SENSOR_TOPICS = ('imu/front', 'imu/rear', 'gyro')


def stamp_ns(msg):
    return msg.header.stamp.sec * NANOSECONDS + msg.header.stamp.nanosec


def start_sim(domain, namespace, parameters):
    """Start sim_node with these parameters (name -> value string); return the Popen."""
    args = [str(executable_path('vdi_sim', 'sim_node')), '--ros-args',
            '-r', f'__ns:={namespace}']
    for name, value in parameters.items():
        args += ['-p', f'{name}:={value}']
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.Popen(args, env=env, stdin=subprocess.DEVNULL, start_new_session=True)


def bench_lockstep(context, domain, namespace, steps, rate_hz):
    node = Node('sim_bench_responder', namespace=namespace, context=context)
    effort = node.create_publisher(EffortCommand, 'effort', 10)
    answer = EffortCommand(mode=EffortCommand.MODE_TORQUE)
    received = []

    def on_truth(msg):
        received.append(time.monotonic())
        answer.header.stamp = msg.header.stamp
        answer.effort = -2000.0 * msg.beta - 500.0 * msg.omega
        effort.publish(answer)
    node.create_subscription(PendulumState, 'truth', on_truth, QoSProfile(depth=100))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sim = start_sim(domain, namespace, {'lockstep': 'true', 'real_time_factor': '0.0',
                                        'rate_hz': rate_hz, 'lockstep_timeout': '5.0'})
    try:
        if not spin_until(executor, lambda: received, 30.0):
            sys.exit('sim_bench: no truth from the sim within 30 s')
        if not spin_until(executor, lambda: len(received) > steps, 10.0 + steps / 50.0):
            sys.exit(f'sim_bench: lockstep stalled after {len(received)} steps')
    finally:
        stop_process(sim, timeout=10.0)
        executor.shutdown()
        node.destroy_node()
    wall = received[steps] - received[0]
    print(f'lockstep (sim process + responder process, rate {rate_hz} Hz): {steps} steps in '
          f'{wall:.2f} s = {steps / wall:.0f} steps/s '
          f'({steps / float(rate_hz) / wall:.1f}x real time)')


def percentile(values, fraction):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def bench_paced(context, domain, namespace, duration, rate_hz, all_topics):
    node = Node('sim_bench_listener', namespace=namespace, context=context)
    sensor_topics = SENSOR_TOPICS if all_topics else ()
    stamps = {topic: [] for topic in sensor_topics + ('truth',)}
    latencies = []
    diagnostics = []

    def recorder(topic):
        def record(msg):
            stamp = stamp_ns(msg)
            stamps[topic].append(stamp)
            if topic == 'truth':
                latencies.append(time.time_ns() - stamp)
        return record
    qos = QoSProfile(depth=1000)
    for topic in sensor_topics:
        node.create_subscription(Imu, topic, recorder(topic), qos)
    node.create_subscription(PendulumState, 'truth', recorder('truth'), qos)
    node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    # Upright and unforced, the body stays balanced for the whole run.
    sim = start_sim(domain, namespace, {'rate_hz': rate_hz, 'initial_beta': '0.0'})
    try:
        if not spin_until(executor, lambda: stamps['truth'], 30.0):
            sys.exit('sim_bench: no truth from the sim within 30 s')
        for values in stamps.values():
            values.clear()
        latencies.clear()
        diagnostics.clear()
        cpu_start, wall_start = cpu_seconds(sim.pid), time.monotonic()
        spin_until(executor, lambda: time.monotonic() - wall_start >= duration, duration + 1.0)
        cpu, wall = cpu_seconds(sim.pid) - cpu_start, time.monotonic() - wall_start
    finally:
        stop_process(sim, timeout=10.0)
        executor.shutdown()
        node.destroy_node()
    truth = stamps['truth']
    period_ns = NANOSECONDS / float(rate_hz)
    produced = round((truth[-1] - truth[0]) / period_ns) + 1
    print(f'paced {rate_hz} Hz for {wall:.1f} s: {len(truth)} truth samples received '
          f'({len(truth) / wall:.1f} Hz), {produced - len(truth)} of {produced} lost')
    if all_topics:
        complete = set(truth).intersection(*(stamps[topic] for topic in sensor_topics))
        print(f'  {len(complete)} samples with all four topics')
    reports = [{value.key: value.value for value in status.values}
               for array in diagnostics for status in array.status
               if status.name == f'{namespace}/vdi_sim']
    if reports:
        rates = ', '.join(report['sample_rate_hz'] for report in reports)
        print(f"  sim's own rate per second (diagnostics): {rates}; overruns "
              f"{int(reports[-1]['overruns']) - int(reports[0]['overruns'])}")
    print(f'  latency now - stamp: p50 {percentile(latencies, 0.5) / 1e6:.2f} ms, p99 '
          f'{percentile(latencies, 0.99) / 1e6:.2f} ms, max {max(latencies) / 1e6:.2f} ms')
    print(f'  sim process CPU: {100.0 * cpu / wall:.0f}% of one core '
          f'({1e6 * cpu / len(truth):.0f} us per sample)')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--mode', choices=('lockstep', 'paced', 'both'), default='both')
    parser.add_argument('--steps', type=int, default=5000, help='lockstep steps (default 5000)')
    parser.add_argument('--rate', default='1000.0',
                        help='paced rate_hz (default 1000); lockstep uses 100')
    parser.add_argument('--duration', type=float, default=10.0,
                        help='paced run in s of wall time (default 10)')
    parser.add_argument('--all-topics', action='store_true',
                        help='paced: also listen to imu/front, imu/rear and gyro')
    parser.add_argument('--domain', type=int, default=random.randint(150, 230),
                        help='ROS domain id (default: random in 150-230)')
    args = parser.parse_args()
    context = Context()
    rclpy.init(context=context, domain_id=args.domain)
    namespace = f'/sim_bench_{os.getpid()}'
    try:
        if args.mode in ('lockstep', 'both'):
            bench_lockstep(context, args.domain, namespace, args.steps, '100.0')
        if args.mode in ('paced', 'both'):
            bench_paced(context, args.domain, namespace, args.duration, args.rate,
                        args.all_topics)
    finally:
        context.try_shutdown()


if __name__ == '__main__':
    main()
