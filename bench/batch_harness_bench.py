"""
Throughput of the batch harness against the scalar harness (no ROS).

Torque mode, paper Table I, paper gains with the 1000 N m preset limit, datasheet noise,
100 Hz, 10 s runs from 10 deg, one seed per run. Prints runs per second of wall time and of
this process's CPU time (the machine is shared: CPU time is the one-core figure). Run from the
repository root:

    PYTHONPATH=src/vdi_sim:src/vdi_estimator:src/vdi_controller:src/vdi_common:src/vdi_analysis \
        python bench/batch_harness_bench.py --runs 1024
"""

import argparse
import math
import time

from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario

GOAL = 500.0  # closed-loop runs of 10 s at 100 Hz per second on one core


def timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    value = function()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=1024, help='runs in the batch')
    parser.add_argument('--scalar-runs', type=int, default=5, help='runs of the scalar harness')
    parser.add_argument('--workers', type=int, default=1)
    args = parser.parse_args(argv)
    scenarios = [Scenario(initial_beta=math.radians(10.0), seed=seed,
                          controller={'effort_limit': 1000.0}) for seed in range(args.runs)]
    _, wall, cpu = timed(lambda: [run_closed_loop(s) for s in scenarios[:args.scalar_runs]])
    print(f'scalar harness: {args.scalar_runs / wall:.1f} runs/s wall, '
          f'{args.scalar_runs / cpu:.1f} runs/s CPU')
    batch, wall, cpu = timed(lambda: run_batch(scenarios, traces=False, workers=args.workers))
    label = 'main process ' if args.workers > 1 else ''
    print(f'batch harness, {args.runs} runs, {args.workers} worker(s): {args.runs / wall:.0f} '
          f'runs/s wall, {args.runs / cpu:.0f} runs/s {label}CPU (goal >= {GOAL:.0f} on one '
          'core)')
    print(f'settle time: median {sorted(batch.settle_time)[args.runs // 2]:.2f} s, '
          f'fell {int(batch.fell.sum())}/{args.runs}')


if __name__ == '__main__':
    main()
