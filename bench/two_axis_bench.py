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

--estimators prints instead the OPEN-LOOP estimator table (issue 15): the estimators read the
plant, nothing reads them. A servo on the true hinge angles and rates (stiff PD, not the VDI
controller) sways the body, roll 5° at 0.4 Hz and pitch 7° at 0.3 Hz about gravity's vertical,
on the still and the ship base. Rows, roll and pitch against the two-axis truth (REP-103 angles
of the body to the DEA), errors from t = 2 s, means over the seeds:
  closed_form     vdi_estimator.two_axis, FRONT, REAR, LEFT and the gyro
  accel_tilt      ONE IMU, the FRONT accelerometer and the gyro (the peers): roll
                  atan2(f_y, f_z), pitch atan2(−f_x, hypot(f_y, f_z))
  complementary   per axis, gyro ω_x (roll) and ω_y (pitch) integrated, accel_tilt below 1/τ,
                  τ = 1 s (small-angle: body rates taken for the angle rates)
  madgwick        ahrs Madgwick 6-axis, default gain, roll and pitch of its quaternion
  gravity_truth   the true angles to gravity: what a perfect gravity-tilt sensor would show
Section 9's noise formula for the closed form, near upright, per sample with the true g̃:
σ_roll = σ_a √(1/2 + 3/2 (l/w)²) / g̃, σ_pitch = σ_a √(1/2 + 2 (l/d)²) / g̃; shown with the RMS
of the estimator's own first-order covariance and the ratio measured / formula.
"""

import argparse
import math

from ahrs.filters import Madgwick
from estimator_bench import ahrs_quaternions, complementary, errors
from estimator_bench import quaternion_pitch, quaternion_roll, tilt_quaternion
import numpy as np

from vdi_analysis.two_axis_harness import run_two_axis
from vdi_estimator.two_axis import TwoAxisClosedForm
from vdi_sim.mujoco_plant import MujocoPlant
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import DEFAULT_ACCEL_NOISE_DENSITY, TwoAxisSensorNoise

SHIP = make_profile('sine', 1.5, 5.0, heave_amplitude=1.0, heave_period=4.0,
                    sway_amplitude=1.0, sway_period=7.0)
SCENARIOS = {'still': {}, 'ship': {'profile': SHIP}, 'no_left': {'left': False}}
OPEN_LOOP_SCENARIOS = {'still': None, 'ship': SHIP}
# Sway of the servo reference: (amplitude rad, frequency Hz) of roll and pitch.
SWAY = ((math.radians(5.0), 0.4), (math.radians(7.0), 0.3))
ESTIMATORS = ('closed_form', 'accel_tilt', 'complementary', 'madgwick', 'gravity_truth')
SETTLE = 2.0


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


def sway_servo(params, natural=3.0 * math.pi, damping_ratio=0.7):
    """
    Return effort(t, truth): a PD servo of the hinge angles on the sway SWAY.

    The stiffness beats gravity's m g r_C and leaves a natural frequency `natural` (rad/s) on
    I_O; the rates are the body's ω_x, ω_y (the hinge rates to first order in the tilt).
    """
    stiffness = params.mass * params.gravity * params.com_distance \
        + params.inertia_base * natural ** 2
    damping = 2.0 * damping_ratio * params.inertia_base * natural

    def effort(t, truth):
        angles = (truth.gravity_roll, truth.gravity_pitch)
        return tuple(stiffness * (a * math.sin(2.0 * math.pi * f * t) - angle)
                     - damping * rate
                     for (a, f), angle, rate in zip(SWAY, angles, truth.omega[:2]))
    return effort


def open_loop_run(profile, duration, seed, rate_hz=100.0, substeps=4):
    """Return {estimator: (roll RMS, roll max, pitch RMS, pitch max)} and the noise figures."""
    plant = MujocoPlant(profile=profile)
    geometry, left_offset = plant.geometry
    sensors = TwoAxisSensorNoise(rate_hz, seed=seed)
    estimator = TwoAxisClosedForm(geometry, left_offset=left_offset)
    servo = sway_servo(plant.params)
    dt = 1.0 / rate_hz
    t = np.arange(int(round(duration * rate_hz)) + 1) * dt
    rows, front, gyro = [], [], []
    for tk in t.tolist():
        effort = servo(tk, plant.truth())
        truth = plant.truth(effort)
        r = sensors.sample(*plant.readings())
        e = estimator.update(tk, r.front, r.rear, r.left, r.gyro, r.accel_variance,
                             r.gyro_variance)
        rows.append((truth.roll, truth.pitch, truth.gravity_roll, truth.gravity_pitch,
                     truth.g_tilde, e.roll, e.pitch, e.covariance[0], e.covariance[3]))
        front.append(r.front)
        gyro.append(r.gyro)
        plant.step(effort, dt, substeps)
    roll, pitch, gravity_roll, gravity_pitch, g_tilde, *closed, var_roll, var_pitch = \
        np.array(rows).T
    front, gyro = np.array(front), np.array(gyro)
    tilt = (np.arctan2(front[:, 1], front[:, 2]),
            np.arctan2(-front[:, 0], np.hypot(front[:, 1], front[:, 2])))
    q = ahrs_quaternions(Madgwick, dt, gyro, front, tilt_quaternion(tilt[0][0], tilt[1][0]))
    estimates = {
        'closed_form': closed,
        'accel_tilt': tilt,
        'complementary': [complementary(dt, gyro[:, i], tilt[i]) for i in (0, 1)],
        'madgwick': (quaternion_roll(q), quaternion_pitch(q)),
        'gravity_truth': (gravity_roll, gravity_pitch),
    }
    mask = t >= SETTLE
    result = {name: errors(r, roll, mask) + errors(p, pitch, mask)
              for name, (r, p) in estimates.items()}
    sigma_a = sensors.accel_sigma
    distance, baseline = geometry.sensor_distance, geometry.sensor_baseline
    inverse_g2 = np.mean(g_tilde[mask] ** -2.0)
    formula = (sigma_a * math.sqrt((0.5 + 1.5 * (distance / left_offset) ** 2) * inverse_g2),
               sigma_a * math.sqrt((0.5 + 2.0 * (distance / baseline) ** 2) * inverse_g2))
    reported = (math.sqrt(np.mean(var_roll[mask])), math.sqrt(np.mean(var_pitch[mask])))
    return result, np.degrees(formula), np.degrees(reported)


def open_loop_table(seeds, duration, scenarios):
    """Run the open-loop estimator scenarios over the seeds; print the table."""
    print(f'open loop, seeds {seeds}, {duration:g} s, 100 Hz, sway roll 5° 0.4 Hz, pitch 7° '
          f'0.3 Hz; errors in degrees against the two-axis truth from t = {SETTLE:g} s')
    print(f'{"scenario":9} {"estimator":14} {"roll RMS":>9} {"roll max":>9} '
          f'{"pitch RMS":>9} {"pitch max":>9}')
    for name in scenarios:
        runs = [open_loop_run(OPEN_LOOP_SCENARIOS[name], duration, seed) for seed in seeds]
        for estimator in ESTIMATORS:
            mean = np.mean([r[0][estimator] for r in runs], axis=0)
            print(f'{name:9} {estimator:14} ' + ' '.join(f'{v:9.3f}' for v in mean))
        measured = np.mean([r[0]['closed_form'][::2] for r in runs], axis=0)
        formula = np.mean([r[1] for r in runs], axis=0)
        reported = np.mean([r[2] for r in runs], axis=0)
        for i, axis in enumerate(('roll', 'pitch')):
            ratio = measured[i] / formula[i]
            print(f'{name:9} closed_form {axis:5} RMS {measured[i]:.4f}°, section 9 formula '
                  f'{formula[i]:.4f}°, reported covariance {reported[i]:.4f}°, measured / '
                  f'formula {ratio:.3f} ({"within" if abs(ratio - 1.0) <= 0.15 else "NOT within"}'
                  ' 15%)')


def main(argv=None):
    """Run the scenarios over the seeds and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seeds', type=int, nargs='+', default=[10, 11, 12])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--scenarios', nargs='+', default=list(SCENARIOS), choices=SCENARIOS)
    parser.add_argument('--estimators', action='store_true',
                        help='print the open-loop estimator table instead (scenarios: '
                        + ' '.join(OPEN_LOOP_SCENARIOS) + ')')
    args = parser.parse_args(argv)
    if args.estimators:
        scenarios = [n for n in args.scenarios if n in OPEN_LOOP_SCENARIOS]
        open_loop_table(args.seeds, args.duration, scenarios)
        return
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
