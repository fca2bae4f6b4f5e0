#!/usr/bin/env python3
"""
Two-axis balance through the MuJoCo plant (vdi_analysis.two_axis_harness): prints a table.

Runs, 100 Hz, datasheet noise, the ROS torque preset on both axes, from roll 6°, pitch 8° at rest:
  still       still base
  ship        surge 1.5 m/s² (5 s), sway 1.0 m/s² (7 s), heave 1.0 m/s² (4 s), sines
  no_left     still base, the estimator without LEFT (gyro backward difference for ω̇_x)
Columns: time into the 0.5° cone for good (tilt of z_b from the DEA), max and RMS tilt after
2.5 s, peak |torque| per axis, RMS estimation error of roll and pitch against truth. Means over
the seeds, worst settling time. Asserts nothing.
"""

import argparse
import math

import numpy as np

from vdi_analysis.two_axis_harness import run_two_axis
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import DEFAULT_ACCEL_NOISE_DENSITY

SHIP = make_profile('sine', 1.5, 5.0, heave_amplitude=1.0, heave_period=4.0,
                    sway_amplitude=1.0, sway_period=7.0)
SCENARIOS = {'still': {}, 'ship': {'profile': SHIP}, 'no_left': {'left': False}}


def summary(run):
    """Return the figures of one run."""
    late = run.t >= 2.5
    ok = np.isfinite(run.roll_estimate) & np.isfinite(run.pitch_estimate)
    return {
        'settle': run.settling_time(),
        'max_tilt': math.degrees(run.tilt[late].max()),
        'rms_tilt': math.degrees(math.sqrt(np.mean(run.tilt[late] ** 2))),
        'peak_roll': float(np.abs(run.effort[:, 0]).max()),
        'peak_pitch': float(np.abs(run.effort[:, 1]).max()),
        'roll_err': math.degrees(math.sqrt(np.mean((run.roll_estimate - run.roll)[ok] ** 2))),
        'pitch_err': math.degrees(math.sqrt(np.mean((run.pitch_estimate - run.pitch)[ok] ** 2))),
        'fell': run.fell,
    }


def main(argv=None):
    """Run the scenarios over the seeds and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seeds', type=int, nargs='+', default=[10, 11, 12])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--scenarios', nargs='+', default=list(SCENARIOS), choices=SCENARIOS)
    args = parser.parse_args(argv)
    print(f'seeds {args.seeds}, {args.duration:g} s, 100 Hz, roll 6°, pitch 8° at t = 0')
    # Section 9's noise floor near upright, for the estimation columns (l = 2, d = w = 0.25).
    sigma_a = DEFAULT_ACCEL_NOISE_DENSITY * math.sqrt(50.0)
    print(f'section 9 noise: roll {math.degrees(sigma_a * math.sqrt(0.5 + 1.5 * 64) / 9.81):.3f}°,'
          f' pitch {math.degrees(sigma_a * math.sqrt(0.5 + 2 * 64) / 9.81):.3f}° RMS')
    print(f'{"scenario":9} {"settle s":>9} {"max tilt°":>9} {"RMS tilt°":>9} '
          f'{"peak Tx":>8} {"peak Ty":>8} {"roll err°":>9} {"pitch err°":>10} fell')
    for name in args.scenarios:
        rows = [summary(run_two_axis(math.radians(6.0), math.radians(8.0), args.duration,
                                     seed=seed, **SCENARIOS[name])) for seed in args.seeds]
        mean = {key: float(np.mean([r[key] for r in rows])) for key in rows[0] if key != 'fell'}
        print(f'{name:9} {max(r["settle"] for r in rows):9.2f} {mean["max_tilt"]:9.3f} '
              f'{mean["rms_tilt"]:9.3f} {max(r["peak_roll"] for r in rows):8.0f} '
              f'{max(r["peak_pitch"] for r in rows):8.0f} {mean["roll_err"]:9.3f} '
              f'{mean["pitch_err"]:10.3f} {sum(r["fell"] for r in rows)}')


if __name__ == '__main__':
    main()
