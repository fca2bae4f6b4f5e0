"""
The gravity angle beta of both estimators against independent planar kinematics.

Every sample from a settle time is checked, on still, swaying and accelerating bases; the seeds
are not the ones the filter was tuned on (0-4) or validated on (100-109).
"""

import math

import numpy as np
import pytest
from vdi_estimator import make_estimator

L, D = 2.0, 0.25
GEOMETRY = (L, D)
G = 9.81
RATE = 100.0
SIGMA_A = 1.57e-3 * math.sqrt(RATE / 2.0)      # datasheet densities at 100 Hz
SIGMA_G = 2.62e-4 * math.sqrt(RATE / 2.0)
MODES = ('closed_form', 'fused')
SEEDS = (31, 32)


def readings(beta, omega, omega_dot, a_h, seed, a_z=0.0):
    """Return t, front, rear, gyro: accelerometers at P -+ d/2 x_b, base accelerating a_h, a_z."""
    beta, omega, omega_dot, a_h, a_z = np.broadcast_arrays(beta, omega, omega_dot, a_h, a_z)
    theta = beta - np.arctan2(a_h, G + a_z)
    g_tilde = np.hypot(a_h, G + a_z)
    rng = np.random.default_rng(seed)
    sensors = []
    for s in (D / 2, -D / 2):
        fx = -g_tilde * np.sin(theta) + L * omega_dot - s * omega ** 2
        fz = g_tilde * np.cos(theta) - s * omega_dot - L * omega ** 2
        exact = np.stack([fx, np.zeros_like(fx), fz], axis=-1)
        sensors.append(exact + rng.normal(0.0, SIGMA_A, exact.shape))
    t = np.arange(beta.size) / RATE
    return t, sensors[0], sensors[1], omega + rng.normal(0.0, SIGMA_G, omega.size)


def estimate(mode, beta, omega, omega_dot, a_h, seed, a_z=0.0):
    t, front, rear, gyro = readings(beta, omega, omega_dot, a_h, seed, a_z)
    est = make_estimator(mode, geometry=GEOMETRY, gravity=G)
    return t, est.batch(t, front, rear, gyro, SIGMA_A ** 2, SIGMA_G ** 2)


def sway(duration, tilt=0.0, amplitude=math.radians(10.0), frequency=0.5):
    t = np.arange(int(round(duration * RATE))) / RATE
    w = 2.0 * math.pi * frequency
    return (tilt + amplitude * np.sin(w * t), amplitude * w * np.cos(w * t),
            -amplitude * w * w * np.sin(w * t))


def square(t, amplitude=2.0, period=4.0):
    return np.where(np.floor(t / (0.5 * period)) % 2 == 0, amplitude, -amplitude)


def swing(duration, sign=1.0, amplitude=3.0, hold=1.0):
    """
    Return beta, omega, omega_dot, a_h of a body held on a DEA that swings through 0.

    a_h = sign A for `hold` s, then sign A cos(pi (t - hold)): phi swings between +-17 deg
    through 0 every second.
    """
    t = np.arange(int(round(duration * RATE))) / RATE
    phase = math.pi * np.clip(t - hold, 0.0, None)
    moving = t > hold
    a = sign * amplitude * np.cos(phase)
    a_dot = np.where(moving, -sign * amplitude * math.pi * np.sin(phase), 0.0)
    a_ddot = np.where(moving, -sign * amplitude * math.pi ** 2 * np.cos(phase), 0.0)
    q = G * G + a * a
    return (np.arctan2(a, G), G * a_dot / q, G * a_ddot / q - 2 * G * a * a_dot ** 2 / q ** 2,
            a)


# Still base: beta is a complementary filter of the gyro against theta. With the gyro's
# angle random walk q = sigma_g^2 dt and theta's noise R = sigma_theta^2 dt (0.735 deg at 100 Hz)
# its error variance is q T / 2 + R / (2 T), minimal (0.03 deg) at T = sqrt(R / q) = 5 s and
# 0.04 deg for the filter's slower anchor (T about 20 s, the a_h allowance of the still model).
# The targets (0.05 deg RMS, 0.2 deg per sample, 5 sigma) hold with that floor.
@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('motion', ['tilt', 'sway'])
def test_beta_on_a_still_base_every_sample(mode, seed, motion):
    amplitude = 0.0 if motion == 'tilt' else math.radians(10.0)
    beta, omega, omega_dot = sway(30.0, math.radians(10.0) if motion == 'tilt' else 0.0, amplitude)
    t, out = estimate(mode, beta, omega, omega_dot, 0.0, seed)
    error = np.degrees(out['beta'] - beta)[t >= 2.0]
    assert np.max(np.abs(error)) <= 0.2
    assert np.sqrt(np.mean(error ** 2)) <= (0.05 if motion == 'tilt' else 0.1)
    np.testing.assert_array_equal(out['phi'], out['beta'] - out['theta'])


# Accelerating bases: a DEA step of 23 deg (a_h +-2 m/s^2, instantly) is taken by a_h within a
# sample while the gyro carries beta; a DEA that swings through 0 every second (the body on it) is
# anchored by the vertical specific force while |phi| is large and carried through the zero
# crossings by the gyro. Bound: 0.5 deg, half the old fused estimate's max on the square wave
# (0.93 deg) and about 2x the worst sample seen on the tuning seeds. On both bases the sign of
# phi is unobservable until the DEA first moves (t = 2 s on the square wave, 1 s on the swing):
# both signs fit every reading, beta is unknown to +-phi there and its variance must say so; the
# first move decides, and the mirrored swing must decide the other way.
@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('base', ['square', 'swing', 'mirrored swing'])
def test_beta_on_an_accelerating_base_every_sample_and_no_branch_flip(mode, seed, base):
    if base == 'square':
        beta, omega, omega_dot = sway(20.0)
        a_h = square(np.arange(beta.size) / RATE)
        first_move = 2.0
    else:
        beta, omega, omega_dot, a_h = swing(20.0, -1.0 if base.startswith('mirrored') else 1.0)
        first_move = 1.0
    t, out = estimate(mode, beta, omega, omega_dot, a_h, seed)
    # A constant a_h below 2.7 m/s^2 (3 sigma of one g_tilde) looks like a still base at first:
    # the moving model needs a few tenths of a second of g_tilde to win.
    undecided = (t >= 0.3) & (t < first_move)
    sigma = np.sqrt(out['beta_variance'])
    assert np.all((np.abs(out['beta'] - beta) <= 3.0 * sigma)[undecided])
    # The decided branch is then anchored by the vertical specific force alone, sigma_beta =
    # sigma_S / (g_tilde sin phi) = 3.6 deg a sample at phi = 11.5 deg (square wave): 3 sigma of
    # its mean is within 0.5 deg after 4.5 s. The swing's |phi| is larger on average.
    late = t >= (6.0 if base == 'square' else 3.0)
    error = np.degrees(out['beta'] - beta)
    assert np.max(np.abs(error[late])) <= 0.5
    if base == 'square':
        # The step's own sample decides: on the wrong branch the new θ needs an a_h whose g̃
        # misses the measured one by 1.6 m/s². From it on, no sample beyond 0.894 deg, the fused
        # β max on this wave when issue 11 was filed (its target; 20 other seeds: at most 0.65).
        assert np.max(np.abs(error[t >= first_move])) <= 0.894
    # never on the mirrored branch theta - phi
    mirrored = beta - 2.0 * np.arctan2(a_h, G)
    leaning = np.abs(beta - mirrored)[late] > math.radians(1.0)
    assert np.all((np.abs(out['beta'] - beta) < np.abs(out['beta'] - mirrored))[late][leaning])


# beta_variance against the actual error, pooled over seeds: never overconfident (mean
# normalized squared error <= 1.5, 99 % of the samples within 3 sigma; chi-square with one
# degree of freedom has 99.7 %), and not vacuous (mean >= 0.05). It is conservative on a still
# base (about 0.2-0.7): the still model allows a_h of 0.02 m/s^2 and the moving model keeps a
# share of at least probability_floor.
@pytest.mark.parametrize('base', ['still', 'square'])
def test_beta_variance_is_consistent_with_the_error(base):
    squared = []
    for seed in SEEDS:
        beta, omega, omega_dot = sway(20.0)
        a_h = square(np.arange(beta.size) / RATE) if base == 'square' else 0.0
        t, out = estimate('closed_form', beta, omega, omega_dot, a_h, seed)
        late = t >= 2.0
        squared.append(((out['beta'] - beta) ** 2 / out['beta_variance'])[late])
    squared = np.concatenate(squared)
    assert 0.05 <= np.mean(squared) <= 1.5
    assert np.mean(squared <= 9.0) >= 0.99


def test_beta_is_unknown_before_the_first_measurement():
    est = make_estimator('closed_form', geometry=GEOMETRY, gravity=G)
    front = rear = [math.nan, 0.0, G]
    e = est.update(0.0, front, rear, 0.0, 1e-4, 1e-6)
    assert math.isnan(e.beta) and math.isnan(e.beta_variance) and math.isnan(e.phi)


def cart_pole(duration, base_mass=20.0, beta0=math.radians(10.0), gains=(3000.0, 800.0),
              excitation=200.0, substeps=10):
    """
    Return beta, omega, omega_dot, a_h and the force F of a body balanced on a cart of mass M.

    An independent rigid body (not vdi_sim's massless base): the Lagrangian of a body (m, r_C,
    I_C, joint damping K_d) on a cart driven by F gives
    (M + m) a_h + m r_C (cos b w' - sin b w^2) = F and m r_C cos b a_h + I_O w' = m g r_C sin b
    - K_d w, integrated with RK4. F = k_p b + k_d w + a 0.7 Hz excitation, held over each
    sample interval: the body sways +-3 deg about upright and a_h +-2 m/s^2, so the DEA crosses 0
    twice a cycle, where only a model of a_h anchors beta.
    """
    m, r, i_c, k_d = 85.0, 1.25, 85.0 * 1.8 ** 2 / 12.0, 2.0
    i_o = i_c + m * r * r

    def accelerations(b, w, force):
        a12 = m * r * math.cos(b)
        b1 = force + m * r * math.sin(b) * w * w
        b2 = m * G * r * math.sin(b) - k_d * w
        det = (base_mass + m) * i_o - a12 * a12
        return (i_o * b1 - a12 * b2) / det, ((base_mass + m) * b2 - a12 * b1) / det

    n = int(round(duration * RATE))
    h = 1.0 / (RATE * substeps)
    b, w, force = beta0, 0.0, 0.0
    out = np.empty((n, 5))
    for k in range(n):
        out[k] = (b, w, accelerations(b, w, force)[1], accelerations(b, w, force)[0], force)
        force = gains[0] * b + gains[1] * w + excitation * math.sin(1.4 * math.pi * k / RATE)
        for _ in range(substeps):
            k1 = (w, accelerations(b, w, force)[1])
            k2 = (w + 0.5 * h * k1[1], accelerations(b + 0.5 * h * k1[0], w + 0.5 * h * k1[1],
                                                     force)[1])
            k3 = (w + 0.5 * h * k2[1], accelerations(b + 0.5 * h * k2[0], w + 0.5 * h * k2[1],
                                                     force)[1])
            k4 = (w + h * k3[1], accelerations(b + h * k3[0], w + h * k3[1], force)[1])
            b += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            w += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return out.T


# Acceleration mode: told the base force, beta's still model predicts a_h = G_F F + G_psi psi and
# learns both gains (no plant parameter; the cart's mass makes them 1/(M + m) and
# m r_C/(M + m), not the massless base's). The still-base bounds (0.2 deg per sample,
# 0.1 deg RMS as on a sway) then hold on this moving base too, and beta is closer than without
# the force (0.08-0.25 deg RMS, up to 0.41 deg, on seeds 31-34: there the DEA's zero crossings
# are bridged by the gyro alone).
@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('seed', SEEDS)
def test_beta_told_the_base_force_on_a_balancing_cart(mode, seed):
    beta, omega, omega_dot, a_h, force = cart_pole(20.0)
    t, front, rear, gyro = readings(beta, omega, omega_dot, a_h, seed)
    errors = []
    for actuation in (None, 'acceleration'):
        est = make_estimator(mode, geometry=GEOMETRY, gravity=G, actuation=actuation)
        out = est.batch(t, front, rear, gyro, SIGMA_A ** 2, SIGMA_G ** 2, applied_effort=force)
        errors.append(np.degrees(out['beta'] - beta)[t >= 3.0])
    blind, told = errors
    assert np.max(np.abs(told)) <= 0.2
    assert np.sqrt(np.mean(told ** 2)) <= min(0.1, np.sqrt(np.mean(blind ** 2)))
    assert np.abs(a_h).max() > 1.5 and np.any(np.diff(np.sign(a_h[t >= 3.0])) != 0)


def test_batch_equals_update_loop_told_the_base_force():
    beta, omega, omega_dot, a_h, force = cart_pole(3.0)
    t, front, rear, gyro = readings(beta, omega, omega_dot, a_h, SEEDS[0])
    est = make_estimator('closed_form', geometry=GEOMETRY, gravity=G, actuation='acceleration')
    loop = [est.update(t[k], front[k], rear[k], gyro[k], SIGMA_A ** 2, SIGMA_G ** 2,
                       applied_effort=force[k]) for k in range(t.size)]
    est.reset()
    batch = est.batch(t, front, rear, gyro, SIGMA_A ** 2, SIGMA_G ** 2, applied_effort=force)
    for name in ('beta', 'beta_variance', 'phi'):
        np.testing.assert_array_equal(batch[name], [getattr(e, name) for e in loop])


def ship_error(mode, seed, duration=30.0):
    """Return t and the beta error (deg) of a 10 deg, 0.5 Hz sway on a heaving, surging base."""
    beta, omega, omega_dot = sway(duration)
    t = np.arange(beta.size) / RATE
    a_h = 1.2 * np.sin(2.0 * math.pi * t / 6.0)
    a_z = 1.2 * np.sin(2.0 * math.pi * t / 3.5 + 1.0)
    t, out = estimate(mode, beta, omega, omega_dot, a_h, seed, a_z)
    return t, np.degrees(out['beta'] - beta)


def ship_bound(t):
    """
    Return the per-sample bound (deg) on beta on a wave base at time t from the start.

    A heave is zero-mean over a few periods (a bounded vertical velocity), and so is a surge:
    the wave model (a_h, a_z the derivatives of stationary velocities, sd sigma_v = 1.10 m/s
    for sigma_a = 1 m/s^2 and a 4 s period) anchors beta by the mean of a_h over its memory,
    as long as the run so far. A beta offset looks like a mean a_h of g beta; over T the
    velocity's change allows a mean of up to 2 sigma_v / T, so sd 2 sigma_v / (g T), and the
    gyro's angle random walk adds 2.62e-4 rad/sqrt(s) sqrt(T). Bound: 4 sd, the error being
    correlated over the window (a 30 s run has a few independent draws).
    """
    return 4.0 * np.degrees(np.sqrt((2.0 * 1.10 / (G * t)) ** 2 + 2.62e-4 ** 2 * t))


# A body swaying on a ship (surge 1.2 m/s^2 at 6 s, heave 1.2 m/s^2 at 3.5 s): with a_z = 0
# assumed the heave was read as beta through g_tilde sin(phi) (1 m/s^2 at phi = 5 deg: 30 deg).
# Every sample from 10 s (bound 5.2 deg there, 1.8 deg at 30 s) within ship_bound.
@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('seed', SEEDS)
def test_beta_on_a_heaving_and_surging_base_every_sample(mode, seed):
    t, error = ship_error(mode, seed)
    late = t >= 10.0
    assert np.all(np.abs(error[late]) <= ship_bound(t[late]))
