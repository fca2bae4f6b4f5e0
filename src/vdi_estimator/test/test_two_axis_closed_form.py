"""Two-axis closed form against rigid-body kinematics written here, the planar form, and noise."""

import math

import numpy as np
import pytest
from vdi_estimator.closed_form import ClosedFormEstimator
from vdi_estimator.estimate import (
    MSG_BAD_VARIANCE, MSG_FREE_FALL, MSG_NONFINITE_ACCEL, MSG_NONFINITE_GYRO, STATUS_DEGRADED,
    STATUS_INVALID, STATUS_OK)
from vdi_estimator.two_axis import (
    MSG_NO_LEFT, MSG_NO_ROLL_ACCELERATION, TwoAxisClosedForm, TwoAxisEstimate)

L, D, W = 2.0, 0.25, 0.25
RATE_HZ = 100.0
SIGMA_A = 1.57e-3 * math.sqrt(RATE_HZ / 2)
SIGMA_G = 2.62e-4 * math.sqrt(RATE_HZ / 2)


def rotation(roll, pitch, yaw=0.0):
    """Return R = Rz(yaw) Ry(pitch) Rx(roll) (REP-103 fixed axes X-Y-Z)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def readings(f_o, omega, omega_dot):
    """Return (front, rear, left): f_s = f_O + ω̇ × r_s + ω × (ω × r_s), r_s from O, body frame."""
    f_o, omega, omega_dot = (np.asarray(v, dtype=float) for v in (f_o, omega, omega_dot))
    out = []
    for r in ((D / 2, 0, L), (-D / 2, 0, L), (0, W, L)):
        r = np.array(r, dtype=float)
        out.append(f_o + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r)))
    return out


# A body leaning 10° right of the DEA in roll and 15° back in pitch, the DEA itself tilted by a
# base acceleration, turning about all three axes.
TILT = (math.radians(-10.0), math.radians(-15.0))
G_TILDE = math.hypot(9.81, 2.0)
U_TRUE = rotation(*TILT, yaw=0.3).T @ np.array([0.0, 0.0, 1.0])
OMEGA = np.array([0.4, -0.7, 0.25])
OMEGA_DOT = np.array([-1.5, 2.0, 0.8])


def estimator(**kwargs):
    return TwoAxisClosedForm((L, D), left_offset=W, **kwargs)


def test_recovers_the_dea_roll_pitch_and_rates_of_a_3d_state():
    front, rear, left = readings(G_TILDE * U_TRUE, OMEGA, OMEGA_DOT)
    e = estimator().update(0.0, front, rear, left, OMEGA, 0.0, 0.0)
    assert (e.status, e.message) == (STATUS_OK, '')
    np.testing.assert_allclose(e.dea, U_TRUE, rtol=0, atol=1e-13)
    assert e.g_tilde == pytest.approx(G_TILDE, rel=1e-13)
    assert (e.roll, e.pitch) == pytest.approx(TILT, abs=1e-13)
    # Rates: finite difference of the angles of u(t) = exp(-[ω]t) u, a steady DEA in the body.
    h = 1e-6
    angles = []
    for s in (-h, h):
        u = U_TRUE - s * np.cross(OMEGA, U_TRUE)
        u = u / np.linalg.norm(u)
        angles.append((math.atan2(u[1], u[2]), math.atan2(-u[0], math.hypot(u[1], u[2]))))
    rates = (np.array(angles[1]) - np.array(angles[0])) / (2 * h)
    assert (e.roll_rate, e.pitch_rate) == pytest.approx(tuple(rates), abs=1e-8)


def test_at_rest_reads_roll_and_pitch_from_gravity():
    roll, pitch = math.radians(6.0), math.radians(8.0)
    f_o = rotation(roll, pitch).T @ np.array([0.0, 0.0, 9.81])
    e = estimator().update(0.0, *readings(f_o, np.zeros(3), np.zeros(3)), np.zeros(3), 0.0, 0.0)
    assert (e.roll, e.pitch) == pytest.approx((roll, pitch), abs=1e-14)


def planar_readings(theta, omega, omega_dot, g_tilde):
    f_o = g_tilde * np.array([-math.sin(theta), 0.0, math.cos(theta)])
    return readings(f_o, (0.0, omega, 0.0), (0.0, omega_dot, 0.0))


@pytest.mark.parametrize('theta,omega,omega_dot,g_tilde', [
    (0.0, 0.0, 0.0, 9.81), (0.3, -1.2, 4.0, 10.2), (-1.2, 2.5, -7.0, 8.0), (1.5, 0.1, 0.0, 9.81)])
def test_reduces_to_the_planar_closed_form_with_the_gyro_centripetal_term(
        theta, omega, omega_dot, g_tilde):
    front, rear, left = planar_readings(theta, omega, omega_dot, g_tilde)
    # Planar noise (x and z only, LEFT reading the centre as in planar motion) keeps the reduction
    # exact: the y terms vanish identically.
    rng = np.random.default_rng(1)
    for k in range(3):
        noise_f, noise_r = rng.normal(0.0, SIGMA_A, (2, 3)) * (1, 0, 1)
        f, r = front + noise_f, rear + noise_r
        gyro_rate = omega + rng.normal(0.0, SIGMA_G)
        planar = ClosedFormEstimator((L, D), centripetal_source='gyro').update(
            0.0, f, r, gyro_rate, SIGMA_A ** 2, SIGMA_G ** 2)
        two = estimator().update(0.0, f, r, 0.5 * (f + r), (0.0, gyro_rate, 0.0), SIGMA_A ** 2,
                                 SIGMA_G ** 2)
        assert two.roll == 0.0 and two.roll_rate == 0.0
        assert two.pitch == pytest.approx(planar.theta, abs=1e-12)
        assert two.pitch_rate == pytest.approx(planar.theta_dot, abs=1e-12)
        assert two.g_tilde == pytest.approx(planar.g_tilde, abs=1e-12)
        assert two.covariance[3] == pytest.approx(planar.theta_variance, rel=1e-12)


def noisy_estimates(n, left=True, seed=0):
    """Return the estimates of n noisy samples of one 3-D state (ω̇_x = 0 without LEFT)."""
    rng = np.random.default_rng(seed)
    # Without LEFT, a steady ω_x is what makes the gyro slope's truth (0) that of the state.
    omega_dot = OMEGA_DOT if left else OMEGA_DOT * (0, 1, 1)
    clean = readings(G_TILDE * U_TRUE, OMEGA, omega_dot)
    est = estimator()
    out = []
    for k in range(n):
        f, r, lft = (c + rng.normal(0.0, SIGMA_A, 3) for c in clean)
        gyro = OMEGA + rng.normal(0.0, SIGMA_G, 3)
        out.append(est.update(k / RATE_HZ, f, r, lft if left else None, gyro, SIGMA_A ** 2,
                              SIGMA_G ** 2))
    return out


def test_covariance_matches_monte_carlo_with_left():
    # 4000 samples: the sample variance is within 3 sqrt(2/N) = 6.7 % of the true one.
    estimates = noisy_estimates(4000)
    angles = np.array([(e.roll, e.pitch) for e in estimates])
    mc = np.cov(angles.T)
    predicted = np.array(estimates[-1].covariance).reshape(2, 2)
    np.testing.assert_allclose(np.diag(mc), np.diag(predicted), rtol=0.067)
    # Correlation coefficient: standard error 1/sqrt(N) = 0.016.
    rho_mc = mc[0, 1] / math.sqrt(mc[0, 0] * mc[1, 1])
    rho = predicted[0, 1] / math.sqrt(predicted[0, 0] * predicted[1, 1])
    assert rho_mc == pytest.approx(rho, abs=0.05)
    # Bias: the mean is within 4 standard errors of the truth.
    assert np.all(np.abs(angles.mean(axis=0) - TILT) < 4 * np.sqrt(np.diag(predicted) / 4000))


def test_near_upright_roll_noise_is_the_spec_formula():
    e = estimator().update(0.0, *readings((0, 0, 9.81), (0, 0, 0), (0, 0, 0)), (0, 0, 0),
                           SIGMA_A ** 2, SIGMA_G ** 2)
    roll_sigma = SIGMA_A * math.sqrt(0.5 + 1.5 * (L / W) ** 2) / 9.81
    pitch_sigma = SIGMA_A * math.sqrt(0.5 + 2 * (L / D) ** 2) / 9.81
    assert math.sqrt(e.covariance[0]) == pytest.approx(roll_sigma, rel=1e-12)
    assert math.sqrt(e.covariance[3]) == pytest.approx(pitch_sigma, rel=1e-12)


def test_without_left_the_gyro_slope_gives_the_roll_acceleration():
    clean = readings(G_TILDE * U_TRUE, OMEGA, OMEGA_DOT)
    est = estimator()
    first = est.update(0.0, clean[0], clean[1], None, OMEGA, 0.0, 0.0)
    assert (first.status, first.message) == (STATUS_INVALID, MSG_NO_ROLL_ACCELERATION)
    for k in range(1, 6):
        # ω_x exactly linear in time: the slope is exact, so is the estimate.
        gyro = OMEGA + (OMEGA_DOT[0] * k / RATE_HZ, 0.0, 0.0)
        front, rear, _ = readings(G_TILDE * U_TRUE, gyro, OMEGA_DOT)
        e = est.update(k / RATE_HZ, front, rear, None, gyro, 0.0, 0.0)
        assert (e.status, e.message) == (STATUS_DEGRADED, MSG_NO_LEFT)
        assert (e.roll, e.pitch) == pytest.approx(TILT, abs=1e-10)
    # A non-finite LEFT reading is treated as no LEFT.
    e = est.update(0.06, front, rear, (math.nan, 0, 0), gyro, 0.0, 0.0)
    assert e.status == STATUS_DEGRADED


def test_covariance_matches_monte_carlo_without_left():
    estimates = noisy_estimates(4000, left=False)[10:]
    angles = np.array([(e.roll, e.pitch) for e in estimates])
    predicted = np.array(estimates[-1].covariance).reshape(2, 2)
    # Consecutive slopes share samples, so the roll samples are correlated: compare the variance
    # with a 15 % bound (effective N about N / rate_window = 800: 3 sqrt(2/800) = 15 %).
    np.testing.assert_allclose(np.var(angles, axis=0), np.diag(predicted), rtol=0.15)
    assert predicted[0, 0] > 0.5 * estimator().update(
        0.0, *readings(G_TILDE * U_TRUE, OMEGA, OMEGA_DOT), OMEGA, SIGMA_A ** 2,
        SIGMA_G ** 2).covariance[0]


@pytest.mark.parametrize('change,message', [
    ({'front': (math.nan, 0, 9.81)}, MSG_NONFINITE_ACCEL),
    ({'gyro': (0, math.inf, 0)}, MSG_NONFINITE_GYRO),
    ({'accel_variance': -1.0}, MSG_BAD_VARIANCE),
    ({'gyro_variance': (0.0, math.nan, 0.0)}, MSG_BAD_VARIANCE),
])
def test_invalid_inputs(change, message):
    front, rear, left = readings((0, 0, 9.81), (0, 0, 0), (0, 0, 0))
    args = {'front': front, 'rear': rear, 'left': left, 'gyro': (0, 0, 0),
            'accel_variance': 1e-4, 'gyro_variance': 1e-6} | change
    e = estimator().update(0.0, **args)
    assert (e.status, e.message) == (STATUS_INVALID, message)
    assert math.isnan(e.roll) and math.isnan(e.pitch)


def test_free_fall_is_invalid_and_keeps_g_tilde():
    e = estimator().update(0.0, *readings((0.3, 0, 1.0), (0, 0, 0), (0, 0, 0)), (0, 0, 0),
                           0.0, 0.0)
    assert (e.status, e.message) == (STATUS_INVALID, MSG_FREE_FALL)
    assert e.g_tilde == pytest.approx(math.hypot(0.3, 1.0))
    assert math.isnan(e.pitch)


def test_gyro_bias_is_subtracted():
    bias = (0.01, -0.02, 0.005)
    clean = readings(G_TILDE * U_TRUE, OMEGA, OMEGA_DOT)
    e = estimator(gyro_bias=bias).update(0.0, *clean, OMEGA + bias, 0.0, 0.0)
    assert (e.roll, e.pitch) == pytest.approx(TILT, abs=1e-13)


def test_parameters_are_checked():
    for kwargs in ({'left_offset': 0.0}, {'min_g_tilde': -1.0}, {'rate_window': 1},
                   {'gyro_bias': (0, 0)}):
        with pytest.raises(ValueError):
            TwoAxisClosedForm((L, D), **kwargs)
    with pytest.raises(ValueError):
        TwoAxisClosedForm((L, 0.0))


def test_estimate_fields_are_the_message_fields():
    assert TwoAxisEstimate.__dataclass_fields__.keys() == {
        'status', 'message', 'dea', 'roll', 'pitch', 'roll_rate', 'pitch_rate', 'g_tilde',
        'covariance'}
