#!/usr/bin/env python3
"""
Inclination estimators against simulated truth: VDI closed form and fused, single-IMU peers.

Prints tables, asserts nothing. Body motion is prescribed kinematically (β(t), ω, ω̇ as its
derivatives; base a_h(t), a_z(t) from vdi_sim.profiles where they have the shape), readings come
from vdi_sim.sensors.SensorSimulator (paper geometry l = 2 m, d = 0.25 m, datasheet noise
1.57e-3 m/s²/√Hz and 2.62e-4 rad/s/√Hz).

Scenarios (60 s each, --quick 20 s):
  static    body tilted 10°, base still
  sway      body swaying 10° at 0.5 Hz, base still
  square    the sway on a base with a_h = ±2 m/s², square wave of period 4 s (instant steps: the
            DEA jumps by 23°)
  square50  the same square wave with raised-cosine edges of 50 ms (vdi_sim 'smooth_square')
  ship      the sway on a base with surge 1.5 m/s² at 0.2 Hz and heave 1 m/s² at 0.25 Hz
  elevator  the sway in an elevator: a_z = +1.5 m/s² for 2 s, 4 s at constant speed, −1.5 m/s²
            for 2 s, 4 s at rest (a 12 s ride, repeated; no horizontal motion)
  bias      the sway on a still base for 600 s (--quick 120 s), gyro bias 0.5°/s
  dea_step  base a_h = ±3 m/s², period 4 s, raised-cosine edges of 0.1 s; a balancing loop
            (critically damped, settles in 1.5 s) holds the body on the DEA: θ jumps by 34°
            within each edge, then returns to 0
  dea_mirror
            dea_step mirrored (−a_h, −β): until the first edge its readings are those of
            dea_step with φ of the other sign, so the pair shows what the sign costs
  dea_held  the same base, the body held exactly on the DEA (θ ≡ 0; ω̇ up to 276 rad/s²)

Estimators:
  closed_form, fused   the VDI pair (FRONT/REAR) plus the gyro; they estimate θ, the angle to the
                       DEA, and β, the angle to gravity, from the gyro anchored by the specific
                       force at O (estimate.GravityAngleFilter; its models of a_z = 0 read the
                       heave of 'ship' as β, its wave model takes it once it shows);
                       φ = β − θ. On 'square', 'dea_step', 'dea_mirror' and 'dea_held' the
                       sign of φ is unobservable until the DEA first moves, at t = 2 s: on
                       'square' the first sample counted is the step, which decides; on the
                       others the first ones counted are undecided.
  peers                ONE accelerometer at the sensor point P plus the same gyro; they estimate β,
                       the angle to gravity: accelerometer tilt atan2(−f_x, f_z), gyro integration
                       from the first tilt, a complementary filter (τ = 1 s), a 2-state Kalman
                       filter (angle, gyro bias), Madgwick and Mahony from `ahrs` (6-axis IMU
                       update, default gains, planar data fed in 3-D: gyro [0, ω, 0], accel
                       [f_x, f_y, f_z] in vdi_body axes; pitch of the quaternion).
Every estimate is compared with truth θ (what a balancing controller needs) and with truth β.
Errors count from t = 2 s (start-up excluded for everybody); the means over the seeds are shown.
Defaults: seeds 10 11 12 (the fused filter was tuned on seeds 0-2), rates 10 and 100 Hz.
"""

import argparse
from collections import namedtuple
import math
import os
import sys
import time

from ahrs.filters import Madgwick, Mahony
import numpy as np
from scipy import signal

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, 'src', 'vdi_sim'), os.path.join(ROOT, 'src', 'vdi_estimator')]

from vdi_estimator.closed_form import ClosedFormEstimator  # noqa: E402
from vdi_estimator.fused import FusedEstimator  # noqa: E402
from vdi_sim.profiles import make_profile  # noqa: E402
from vdi_sim.sensors import Geometry, SensorSimulator  # noqa: E402

GRAVITY = 9.81
GEOMETRY = Geometry(sensor_distance=2.0, sensor_baseline=0.25)
# The peers' IMU sits at P itself (a baseline of 1 nm: only its front accelerometer is used).
POINT = Geometry(sensor_distance=2.0, sensor_baseline=1e-9)
ACCEL_DENSITY = 1.57e-3
GYRO_DENSITY = 2.62e-4
SETTLE = 2.0
ESTIMATORS = ('closed_form', 'fused', 'accel_tilt', 'gyro_int', 'complementary', 'kf_2state',
              'madgwick', 'mahony')
# Fused at 100 Hz: θ RMS targets in degrees (the lead's brief).
TARGETS = {'static': 0.02, 'sway': 0.02, 'square': 0.15, 'square50': 0.10, 'ship': 0.20,
           'dea_step': 0.25, 'dea_mirror': 0.25, 'dea_held': 0.25}
# β at 100 Hz against issue 11 (RMS, max in degrees; None: no target): a still base 0.05 / 0.2,
# a sway 0.1 RMS, elsewhere the fused β max when the issue was filed (square and dea_held: of
# --quick runs at its commit; ship had none, β was NaN with heave). On dea_step the sign of φ
# is unobservable until t = 2 s (θ = 0, ω = 0: the readings of β = ±17° are identically
# distributed), so an estimator that errs less than 17.0° there at t = 2 s errs more than 17.0°
# on the mirrored run: 15.2° was the old resolver's default sign, not a reachable bound. On
# dea_mirror that resolver had 24.2 (--quick).
BETA_TARGETS = {'static': (0.05, 0.2), 'sway': (0.1, None), 'square': (None, 0.894),
                'dea_step': (None, 15.2), 'dea_mirror': (None, 24.2), 'dea_held': (None, 35.5),
                'bias': (None, 4.7)}
SCENARIOS = ('static', 'sway', 'square', 'square50', 'ship', 'elevator', 'bias', 'dea_step',
             'dea_mirror', 'dea_held')
Kinematics = namedtuple('Kinematics', 'beta omega omega_dot base_acceleration '
                        'base_vertical_acceleration')


def sway(t, amplitude=math.radians(10.0), frequency=0.5):
    """Return β, ω, ω̇ of a sinusoidal sway."""
    w = 2.0 * math.pi * frequency
    return amplitude * np.sin(w * t), amplitude * w * np.cos(w * t), -amplitude * w * w * np.sin(
        w * t)


def sampled(profile, t):
    """Return a_h, a_z of a vdi_sim profile at the times t."""
    return np.array([profile(tk) for tk in t.tolist()]).T


def smooth_square(t, amplitude, period, edge):
    """
    Return a square wave ±amplitude (+ first) with raised-cosine edges of `edge` s.

    Returns the wave and its first two time derivatives.
    """
    half = 0.5 * period
    k = np.floor(t / half)
    progress = np.clip((t - k * half) / edge, 0.0, 1.0)
    on_edge = (k > 0) & (progress < 1.0)
    now = np.where(k % 2 == 0, 1.0, -1.0)
    shape = np.where(k == 0, 1.0, 0.5 - 0.5 * np.cos(math.pi * progress))
    rate = math.pi / edge
    slope = np.where(on_edge, 0.5 * rate * np.sin(math.pi * progress), 0.0)
    curve = np.where(on_edge, 0.5 * rate * rate * np.cos(math.pi * progress), 0.0)
    return (amplitude * (-now + 2.0 * now * shape), 2.0 * amplitude * now * slope,
            2.0 * amplitude * now * curve)


DEA_STEP = {'amplitude': 3.0, 'period': 4.0, 'edge': 0.1}


def follower(t, natural=math.pi, step=1e-3):
    """
    Return β, ω, ω̇, a_h: the base steps (DEA_STEP), a balancing loop brings the body back.

    The loop is a critically damped second-order follower of φ with natural frequency
    `natural` (settles in about 1.5 s), integrated on a 1 ms grid; θ = β − φ jumps by 2 φ_max
    (34°) within each edge and returns to 0.
    """
    fine = np.arange(0.0, t[-1] + step, step)
    phi = np.arctan2(smooth_square(fine, **DEA_STEP)[0], GRAVITY)
    w2 = natural * natural
    loop = signal.StateSpace([[0.0, 1.0], [-w2, -2.0 * natural]], [[0.0], [w2]], np.eye(2),
                             np.zeros((2, 1)))
    _, _, state = signal.lsim(loop, phi, fine, X0=[phi[0], 0.0])
    beta = np.interp(t, fine, state[:, 0])
    omega = np.interp(t, fine, state[:, 1])
    omega_dot = w2 * (np.interp(t, fine, phi) - beta) - 2.0 * natural * omega
    return beta, omega, omega_dot, smooth_square(t, **DEA_STEP)[0]


def held(t):
    """
    Return β, ω, ω̇, a_h: the base steps (DEA_STEP), the body is held exactly on the DEA.

    β = φ = atan(a_h / g), so θ = 0 throughout while ω reaches 9.6 rad/s and ω̇ 276 rad/s² in
    the edges (l ω̇ = 56 g at the sensors: beyond any real accelerometer; a stress case).
    """
    a, a_dot, a_ddot = smooth_square(t, **DEA_STEP)
    u, u_dot, u_ddot = a / GRAVITY, a_dot / GRAVITY, a_ddot / GRAVITY
    den = 1.0 + u * u
    return (np.arctan(u), u_dot / den, (u_ddot * den - 2.0 * u * u_dot * u_dot) / (den * den),
            a)


def scenario(name, rate, quick):
    """Return t, Kinematics arrays and the gyro bias of a scenario."""
    duration = {'bias': 600.0}.get(name, 60.0)
    if quick:
        duration = {'bias': 120.0}.get(name, 20.0)
    t = np.arange(int(round(duration * rate))) / rate
    zero = np.zeros_like(t)
    a_h, a_z = zero, zero
    if name == 'static':
        beta, omega, omega_dot = zero + math.radians(10.0), zero, zero
    elif name in ('dea_step', 'dea_mirror'):
        beta, omega, omega_dot, a_h = follower(t)
        if name == 'dea_mirror':
            beta, omega, omega_dot, a_h = -beta, -omega, -omega_dot, -a_h
    elif name == 'dea_held':
        beta, omega, omega_dot, a_h = held(t)
    else:
        beta, omega, omega_dot = sway(t)
        if name == 'square':
            a_h, a_z = sampled(make_profile('square', amplitude=2.0, period=4.0), t)
        elif name == 'square50':
            a_h, a_z = sampled(make_profile('smooth_square', amplitude=2.0, period=4.0,
                                            edge=0.05), t)
        elif name == 'ship':
            a_h, a_z = sampled(make_profile('sine', amplitude=1.5, period=5.0,
                                            heave_amplitude=1.0, heave_period=4.0), t)
        elif name == 'elevator':
            ride = t % 12.0
            a_z = 1.5 * ((ride >= 2.0) & (ride < 4.0)) - 1.5 * ((ride >= 8.0) & (ride < 10.0))
    bias = math.radians(0.5) if name == 'bias' else 0.0
    return t, Kinematics(beta, omega, omega_dot, a_h, a_z), bias


def readings(t, kin, rate, bias, seed):
    """Return the VDI readings and the peers' single IMU (accelerometer at P) per sample."""
    vdi = SensorSimulator(GEOMETRY, GRAVITY, rate, ACCEL_DENSITY, GYRO_DENSITY, bias, seed)
    imu = SensorSimulator(POINT, GRAVITY, rate, ACCEL_DENSITY, GYRO_DENSITY, 0.0, seed + 1000)
    front, rear, gyro, point = [], [], [], []
    for row in zip(*(a.tolist() for a in kin)):
        k = Kinematics(*row)
        r = vdi.sample(k)
        front.append(r.front)
        rear.append(r.rear)
        gyro.append(r.gyro)
        point.append(imu.sample(k).front)
    return (np.array(front), np.array(rear), np.array(gyro), np.array(point),
            r.accel_variance, r.gyro_variance)


def tilt_quaternion(roll, pitch):
    """Return the quaternion of REP-103 roll then pitch, no yaw (ahrs order w, x, y, z)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    return np.array([cr * cp, sr * cp, cr * sp, -sr * sp])


def quaternion_pitch(q):
    """Return the pitch of quaternions (N, 4): asin(2 (w y − z x)), positive leaning forward."""
    return np.arcsin(np.clip(2.0 * (q[:, 0] * q[:, 2] - q[:, 3] * q[:, 1]), -1.0, 1.0))


def quaternion_roll(q):
    """Return the REP-103 roll of quaternions (N, 4): atan2(2 (w x + y z), 1 − 2 (x² + y²))."""
    return np.arctan2(2.0 * (q[:, 0] * q[:, 1] + q[:, 2] * q[:, 3]),
                      1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2))


def complementary(dt, rate, tilt, tau=1.0):
    """Return a complementary filter of one angle: the gyro rate integrated, tilt below 1/τ."""
    a = tau / (tau + dt)
    drive = a * rate * dt + (1.0 - a) * tilt
    return signal.lfilter([1.0], [1.0, -a], drive, zi=[a * tilt[0]])[0]


def ahrs_quaternions(cls, dt, gyro, accel, q0):
    """Return the (N, 4) quaternions of an `ahrs` 6-axis filter class from q0, default gains."""
    f = cls(frequency=1.0 / dt)
    q = np.empty((len(gyro), 4))
    q[0] = q0
    for k in range(1, len(gyro)):
        # noisy gyro: ahrs skips the update on an exactly zero rate vector
        q[k] = f.updateIMU(q[k - 1], gyr=gyro[k], acc=accel[k])
    return q


def run_peers(dt, point, gyro, accel_variance, gyro_variance):
    """Return {name: β estimate} of the single-IMU peers and their costs in µs/sample."""
    out, cost = {}, {}
    rate = gyro[:, 1]
    start = time.perf_counter()
    tilt = np.arctan2(-point[:, 0], point[:, 2])
    out['accel_tilt'] = tilt
    cost['accel_tilt'] = time.perf_counter() - start
    start = time.perf_counter()
    out['gyro_int'] = tilt[0] + np.concatenate(([0.0], np.cumsum(rate[1:] * dt)))
    cost['gyro_int'] = time.perf_counter() - start
    start = time.perf_counter()
    out['complementary'] = complementary(dt, rate, tilt)
    cost['complementary'] = time.perf_counter() - start
    start = time.perf_counter()
    out['kf_2state'] = kf_2state(dt, tilt, rate, accel_variance, gyro_variance)
    cost['kf_2state'] = time.perf_counter() - start
    for name, cls in (('madgwick', Madgwick), ('mahony', Mahony)):
        start = time.perf_counter()
        out[name] = quaternion_pitch(ahrs_quaternions(cls, dt, gyro, point,
                                                      tilt_quaternion(0.0, tilt[0])))
        cost[name] = time.perf_counter() - start
    return out, {name: 1e6 * c / len(point) for name, c in cost.items()}


def kf_2state(dt, tilt, rate, accel_variance, gyro_variance, bias_walk=1e-8):
    """Return β of a Kalman filter on [β, b_g]: gyro-driven, the accelerometer tilt measured."""
    r = accel_variance / GRAVITY ** 2
    q_beta = gyro_variance * dt * dt
    x0, x1 = tilt[0], 0.0
    p00, p01, p11 = r, 0.0, 1e-4
    out = np.empty(len(tilt))
    out[0] = x0
    for k, (z, w) in enumerate(zip(tilt[1:].tolist(), rate[1:].tolist()), 1):
        x0 += (w - x1) * dt
        p00 += -2.0 * dt * p01 + dt * dt * p11 + q_beta
        p01 -= dt * p11
        p11 += bias_walk * dt
        s = p00 + r
        k0, k1 = p00 / s, p01 / s
        nu = z - x0
        x0 += k0 * nu
        x1 += k1 * nu
        p00, p01, p11 = p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01
        out[k] = x0
    return out


def errors(estimate, truth, mask):
    """Return RMS and max |error| in degrees, NaN when more than 1 % of the estimate is NaN."""
    e = np.degrees(estimate[mask] - truth[mask])
    finite = np.isfinite(e)
    if finite.mean() < 0.99:
        return math.nan, math.nan
    e = e[finite]
    return float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e)))


def run(name, rate, seed, quick):
    """Return {estimator: (rms θ, max θ, rms β, max β)}, costs and the fused bias drift."""
    t, kin, bias = scenario(name, rate, quick)
    front, rear, gyro, point, accel_variance, gyro_variance = readings(t, kin, rate, bias, seed)
    phi = np.arctan2(kin.base_acceleration, GRAVITY + kin.base_vertical_acceleration)
    theta, beta = kin.beta - phi, kin.beta
    estimates, cost = {}, {}
    for label, cls in (('closed_form', ClosedFormEstimator), ('fused', FusedEstimator)):
        start = time.perf_counter()
        out = cls(GEOMETRY, GRAVITY).batch(t, front, rear, gyro[:, 1], accel_variance,
                                           gyro_variance)
        cost[label] = 1e6 * (time.perf_counter() - start) / len(t)
        estimates[label] = (out['theta'], out['beta'])
    peers, peer_cost = run_peers(1.0 / rate, point, gyro, accel_variance, gyro_variance)
    cost.update(peer_cost)
    estimates.update((label, (b, b)) for label, b in peers.items())
    mask = t >= SETTLE
    result = {label: errors(th, theta, mask) + errors(b, beta, mask)
              for label, (th, b) in estimates.items()}
    drift = math.nan
    if name == 'bias':
        e = np.degrees(estimates['fused'][0] - theta)
        drift = float(np.mean(e[t >= t[-1] - 60.0]) - np.mean(e[mask & (t < SETTLE + 60.0)]))
    return result, cost, drift


def timing(repeats=5, seconds=20.0):
    """Return µs/sample of closed_form and fused: scalar update loop and batch, best of repeats."""
    t, kin, _ = scenario('sway', 100.0, True)
    n = int(seconds * 100.0)
    t = t[:n]
    kin = Kinematics(*(a[:n] for a in kin))
    front, rear, gyro, _, va, vg = readings(t, kin, 100.0, 0.0, 0)
    rows = list(zip(t.tolist(), front.tolist(), rear.tolist(), gyro[:, 1].tolist()))
    out = {}
    for label, cls in (('closed_form', ClosedFormEstimator), ('fused', FusedEstimator)):
        scalar = vector = math.inf
        for _ in range(repeats):
            est = cls(GEOMETRY, GRAVITY)
            start = time.perf_counter()
            for tk, f, r, g in rows:
                est.update(tk, f, r, g, va, vg)
            scalar = min(scalar, time.perf_counter() - start)
            est = cls(GEOMETRY, GRAVITY)
            start = time.perf_counter()
            est.batch(t, front, rear, gyro[:, 1], va, vg)
            vector = min(vector, time.perf_counter() - start)
        out[label] = (1e6 * scalar / n, 1e6 * vector / n)
    return out


def fmt(value, width=7, digits=3):
    """Format a number for the tables ('n/a' for NaN)."""
    return f'{value:{width}.{digits}f}' if math.isfinite(value) else f'{"n/a":>{width}}'


def table(title, rows, index):
    """Print one table: rows {(scenario, rate): {estimator: tuple}}, column `index` of tuples."""
    print(f'\n{title}')
    print(f'{"scenario":10s}{"Hz":>5s} ' + ' '.join(f'{e:>13s}' for e in ESTIMATORS))
    for (name, rate), res in rows.items():
        print(f'{name:10s}{rate:5.0f} ' + ' '.join(fmt(res[e][index], 13) for e in ESTIMATORS))


def main(argv=None):
    """Parse the arguments, run every scenario, rate and seed, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--quick', action='store_true',
                        help='20 s scenarios (120 s for the bias run) instead of 60 s (600 s)')
    parser.add_argument('--seeds', type=int, nargs='+', default=[10, 11, 12],
                        help='noise seeds, results are their mean (default: 10 11 12)')
    parser.add_argument('--rates', type=float, nargs='+', default=[10.0, 100.0],
                        help='sample rates in Hz (default: 10 100)')
    parser.add_argument('--scenarios', nargs='+', default=list(SCENARIOS), choices=SCENARIOS,
                        metavar='NAME', help='subset of: ' + ' '.join(SCENARIOS))
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows, costs, drifts = {}, {}, {}
    for name in args.scenarios:
        for rate in args.rates:
            runs = [run(name, rate, seed, args.quick) for seed in args.seeds]
            rows[(name, rate)] = {e: tuple(np.mean([r[0][e] for r in runs], axis=0))
                                  for e in ESTIMATORS}
            for e in ESTIMATORS:
                costs.setdefault(e, []).extend(r[1][e] for r in runs)
            drifts[(name, rate)] = float(np.mean([r[2] for r in runs]))
    print(f'seeds {args.seeds}, errors in degrees from t = {SETTLE:g} s, mean over seeds'
          + (' (--quick)' if args.quick else ''))
    table('theta error vs truth THETA (angle to the DEA), RMS', rows, 0)
    table('theta error vs truth THETA, max |error|', rows, 1)
    table('beta error vs truth BETA (angle to gravity), RMS; VDI: GravityAngleFilter', rows, 2)
    table('beta error vs truth BETA, max |error|', rows, 3)
    print('\nfused at 100 Hz against the targets (theta RMS; never worse than closed_form):')
    for (name, rate), res in rows.items():
        if rate != 100.0:
            continue
        fused, closed = res['fused'], res['closed_form']
        target = TARGETS.get(name)
        verdict = ('met' if fused[0] <= target else 'MISSED') if target else ''
        better = fused[0] <= closed[0] and fused[1] <= closed[1]
        extra = (f'  bias-run drift (last 60 s minus first 60 s) {drifts[(name, rate)]:+.4f} deg'
                 if name == 'bias' else '')
        print(f'  {name:9s} rms {fused[0]:.4f} (target {target if target else "-"}) '
              f'{verdict:6s} max {fused[1]:.3f}; vs closed_form '
              f'{"not worse" if better else "WORSE"} ({closed[0]:.3f} / {closed[1]:.3f}){extra}')
    print('\nbeta at 100 Hz against issue 11 (VDI GravityAngleFilter; rms / max):')
    for (name, rate), res in rows.items():
        if rate != 100.0 or name not in BETA_TARGETS:
            continue
        for label in ('closed_form', 'fused'):
            rms, peak = res[label][2:4]
            verdict = all(value <= target for value, target in zip((rms, peak), BETA_TARGETS[name])
                          if target is not None)
            print(f'  {name:9s} {label:12s} {rms:.3f} / {peak:.3f} (targets '
                  + ' / '.join('-' if v is None else f'{v:g}' for v in BETA_TARGETS[name])
                  + f') {"met" if verdict else "MISSED"}')
    for (name, rate), res in rows.items():
        if rate == 10.0:
            fused, closed = res['fused'], res['closed_form']
            if not (fused[0] <= closed[0] and fused[1] <= closed[1]):
                print(f'  10 Hz {name}: fused WORSE than closed_form')
    print('\nper-sample cost in the runs above (µs; VDI: batch, peers: their loop or vector):')
    print('  ' + ', '.join(f'{e} {np.median(costs[e]):.1f}' for e in ESTIMATORS))
    print('per-sample cost, 100 Hz sway, best of 5 (µs): scalar update loop / batch')
    for label, (scalar, vector) in timing().items():
        print(f'  {label:12s} {scalar:7.1f} / {vector:7.1f}')
    print(f'\nwall time {time.perf_counter() - start:.0f} s')


if __name__ == '__main__':
    main()
