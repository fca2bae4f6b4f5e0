"""
Benchmark of the adaptive controllers in the pure closed loop (no ROS).

Paper Table I (I_C = m L^2 / 12), paper gains, datasheet noise, 100 Hz, closed-form estimator.
Run from the repository root:

    PYTHONPATH=src/vdi_sim:src/vdi_estimator:src/vdi_controller:src/vdi_common:src/vdi_analysis \
        python bench/controller_bench.py
"""

import argparse
from dataclasses import replace
import math
import time

import numpy as np

from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_analysis.sweep import largest_recoverable
from vdi_analysis.sweep import with_parameter

GOAL_SETTLE = 1.5  # s, torque mode from 10 deg into +-0.5 deg
GOAL_PEAK = 600.0  # N m


def torque_row(result):
    return (f'{math.degrees(result.scenario.initial_beta):5.1f} | {result.settle_time:6.2f} | '
            f'{math.degrees(result.steady_rms):5.3f} | {result.peak_effort:6.0f} | '
            f'{result.effort_min:6.0f} .. {result.effort_max:5.0f}')


def goal_check(scenario):
    print('## Torque mode from 10 deg')
    ten = replace(scenario, initial_beta=math.radians(10.0))
    limited = with_parameter(ten, 'effort_limit', GOAL_PEAK)
    quiet = replace(ten, accel_noise_density=0.0, gyro_noise_density=0.0)
    for label, case in (('paper law', ten), (f'effort_limit {GOAL_PEAK:.0f}', limited),
                        ('paper law, no noise', quiet)):
        result = run_closed_loop(case)
        met = result.settle_time <= GOAL_SETTLE and result.peak_effort <= GOAL_PEAK
        print(f'{label}: settle into +-0.5 deg {result.settle_time:.2f} s (goal <= {GOAL_SETTLE}'
              f' s), peak |T| {result.peak_effort:.0f} N m (goal <= {GOAL_PEAK:.0f}): '
              f'{"met" if met else "NOT met"}')
    seeds = [run_closed_loop(replace(limited, seed=seed)) for seed in range(10)]
    settle = np.array([r.settle_time for r in seeds])
    print(f'effort_limit {GOAL_PEAK:.0f}, seeds 0-9: settle min {settle.min():.2f}, median '
          f'{np.median(settle):.2f}, max {settle.max():.2f} s; goal met by '
          f'{np.sum(settle <= GOAL_SETTLE)}/10')


def paper_angles(scenario):
    print("\n## Torque mode, the paper's angles (steady RMS over the second half of 10 s)")
    print('theta0 (deg) | settle (s) | RMS (deg) | peak |T| | T min .. max (N m)')
    for angle in (7.0, 8.0, 9.0, 10.0):
        print(torque_row(run_closed_loop(replace(scenario, initial_beta=math.radians(angle)))))


def recovery(scenario, step, resolution, box):
    print('\n## Largest recoverable theta0 (from rest; settles into +-0.5 deg within 10 s)')
    print(f'scan in {step:g} deg steps, then bisection to {resolution:g} deg')
    print('effort limit (N m) | paper law, no box | projection box [0, '
          f'{box:g} Theta_TableI] | static limit asin(T / m r_C g)')
    plant = scenario.plant
    for limit in (1000.0, 1500.0):
        limited = with_parameter(scenario, 'effort_limit', limit)
        cells = []
        for candidate in (limited, with_parameter(limited, 'bounds_factor', box)):
            angle = largest_recoverable(candidate, math.radians(2.0), math.radians(74.0),
                                        math.radians(step), math.radians(resolution))
            cells.append(f'{math.degrees(angle):5.2f} deg')
        static = math.asin(min(1.0, limit / (plant.mass * plant.com_distance * plant.gravity)))
        print(f'{limit:6.0f} | {cells[0]} | {cells[1]} | {math.degrees(static):5.1f} deg')


def acceleration(scenario, target, estimator):
    print(f'\n## Acceleration mode, target {target!r}, estimator {estimator or "default"}')
    print('beta0 | fell | theta end, mean last 1 s (deg) | beta end, mean last 1 s | '
          'F_C min .. max (N) | a_h min .. max, end (m/s^2) | beta end without noise')
    for angle in (15.0, 20.0, 25.0, 30.0):
        base = replace(scenario, mode='acceleration', initial_beta=math.radians(angle),
                       controller={'acceleration_target': target}, estimator=estimator)
        result = run_closed_loop(base)
        quiet = run_closed_loop(replace(base, accel_noise_density=0.0, gyro_noise_density=0.0))
        last = result.t >= result.t[-1] - 1.0
        theta, beta = result.truth['theta'], result.truth['beta']
        a_h = result.truth['base_acceleration']
        print(f'{angle:4.0f} | {result.fell!s:5} | {math.degrees(theta[-1]):6.2f}, '
              f'{math.degrees(theta[last].mean()):6.2f} | {math.degrees(beta[-1]):6.2f}, '
              f'{math.degrees(beta[last].mean()):6.2f} | {result.effort_min:5.0f} .. '
              f'{result.effort_max:5.0f} | {a_h.min():6.1f} .. {a_h.max():5.1f}, '
              f'{a_h[-1]:5.1f} | {math.degrees(quiet.truth["beta"][-1]):6.2f}')


def speed(scenario):
    times = []
    for _ in range(3):
        start = time.perf_counter()
        run_closed_loop(scenario)
        times.append(time.perf_counter() - start)
    print(f'\n## Harness speed\n10 s at 100 Hz ({int(scenario.duration * 100) + 1} samples, '
          f'{scenario.substeps} RK4 substeps): best {min(times) * 1e3:.0f} ms, '
          f'median {np.median(times) * 1e3:.0f} ms')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--seed', type=int, default=0, help='noise seed (default 0)')
    parser.add_argument('--step', type=float, default=2.0,
                        help='scan step of the recovery search in deg (default 2)')
    parser.add_argument('--resolution', type=float, default=0.25,
                        help='bisection resolution in deg (default 0.25)')
    parser.add_argument('--box', type=float, default=3.0,
                        help='projection box factor over Table I (default 3)')
    args = parser.parse_args(argv)
    scenario = Scenario(seed=args.seed)
    start = time.perf_counter()
    goal_check(scenario)
    paper_angles(scenario)
    recovery(scenario, args.step, args.resolution, args.box)
    acceleration(scenario, 'dea', {})
    acceleration(scenario, 'upright', {})
    acceleration(scenario, 'upright', {'centripetal_source': 'gyro'})
    speed(scenario)
    print(f'\ntotal {time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
