"""
Closed-form VDI estimator (spec vdi-model.md section 3): no integration, so no drift.

From the difference ζ1 = f_front − f_rear and the mean ζ2 = (f_front + f_rear)/2 of the two
body-frame specific forces (after subtracting the accelerometer biases), with k = l/d:

    ω̇ = −ζ1z/d,   S = g̃ sin θ = −ζ2x − k ζ1z
    C = g̃ cos θ = ζ2z − k ζ1x            (centripetal_source 'accelerometers', the paper's)
              or ζ2z + l ω²              ('gyro', ω = ω_g − b_g)
    θ = atan2(S, C),  g̃ = hypot(S, C),  θ̇ = ω_g − b_g

Variances, first order, independent white noise with per-axis variances F_x, F_y, F_z (front)
and R_x, R_y, R_z (rear), gyro variance σ_g². Written out in the raw readings,
S = −(f_x + r_x)/2 − k (f_z − r_z) and C = (f_z + r_z)/2 − k (f_x − r_x), so

    var S     = (F_x + R_x)/4 + k² (F_z + R_z)
    var C     = (F_z + R_z)/4 + k² (F_x + R_x)          or (F_z + R_z)/4 + (2 l ω)² σ_g²
    cov(S, C) = k/2 (F_x − R_x − F_z + R_z)             or k/2 (R_z − F_z)
    var θ     = (C² var S − 2 S C cov + S² var C) / g̃⁴
    var g̃     = (S² var S + 2 S C cov + C² var C) / g̃²
    var ω̇     = (F_z + R_z) / d²

With equal variances σ_a² everywhere the covariance vanishes and var S = σ_a² (1/2 + 2 k²), the
spec's formula. The covariance matters when the two sensors differ: it is what makes a noisy
front x and a noisy rear z pull θ the same way.

Validity (first reason wins for INVALID; DEGRADED reasons are joined, see estimate.classify):
non-finite accelerometer reading, non-finite gyro reading (while gyro_valid), negative or
non-finite variance, g̃ < min_g_tilde: INVALID. |f_y| of either accelerometer above
6 σ_y + 0.5 m/s² (out-of-plane motion) or gyro_valid False: DEGRADED. Unusable quantities are NaN:
everything from the accelerometers for a non-finite accelerometer reading, θ (and φ) in free
fall, the variances for a bad variance.

β, the angle to gravity, and beta_variance come from an estimate.GravityAngleFilter fed with
S, C, their covariance and θ̇ (spec section 3c); φ = β − θ. With actuation 'acceleration' it is
also given the applied effort (the base force F, N) with ω̇ and its covariances with S and C,
cov(S, ω̇) = (l/d²)(F_z + R_z) and cov(C, ω̇) = (R_z − F_z)/(2d) (either form): its still-base
model then predicts a_h from F, which anchors β at φ = 0. While θ is NaN β is only propagated
with θ̇; it is NaN until the first usable sample after reset.

While the gyro is stale or non-finite, θ̇ is the last gyro rate integrated with the
accelerometers' ω̇ (trapezoid; its variance grows by var ω̇ dt² a sample), the centripetal term
comes from the accelerometers whatever centripetal_source says, and θ̇ is NaN ('theta_dot
unknown') when there is no rate to integrate from: none since reset, or a time stamp that did not
increase. The alternatives are worse: the finite difference of θ is 100 °/s noisy at 100 Hz and
√(−ζ1x/d) has no sign.
"""

import math

import numpy as np

from vdi_estimator.estimate import ACTUATIONS
from vdi_estimator.estimate import classify
from vdi_estimator.estimate import Estimate
from vdi_estimator.estimate import estimate_columns
from vdi_estimator.estimate import geometry_lengths
from vdi_estimator.estimate import GravityAngleFilter
from vdi_estimator.estimate import out_of_plane
from vdi_estimator.estimate import split_accel_variance

CENTRIPETAL_SOURCES = ('accelerometers', 'gyro')


# The three functions below use arithmetic operators only, so they give bit-identical results on
# floats (update) and on numpy arrays (batch, and the batch harness's N loops at once): that is
# their contract, tested in test_closed_form.py.
def sine_terms(lever, d, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr):
    """Return ω̇, var ω̇, S, var S and the covariances of ω̇ with S and with C (either form)."""
    z1z = fzf - fzr
    omega_dot = -z1z / d
    var_omega_dot = (vzf + vzr) / (d * d)
    s = -0.5 * (fxf + fxr) - lever * z1z
    var_s = 0.25 * (vxf + vxr) + lever * lever * (vzf + vzr)
    return (omega_dot, var_omega_dot, s, var_s, lever * (vzf + vzr) / d,
            0.5 * (vzr - vzf) / d)


def cosine_accelerometers(lever, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr):
    """Return C = ζ2z − k ζ1x, var C and cov(S, C)."""
    c = 0.5 * (fzf + fzr) - lever * (fxf - fxr)
    var_c = 0.25 * (vzf + vzr) + lever * lever * (vxf + vxr)
    cov = 0.5 * lever * (vxf - vxr - vzf + vzr)
    return c, var_c, cov


def cosine_gyro(lever, distance, fzf, fzr, vzf, vzr, omega, var_omega):
    """Return C = ζ2z + l ω², var C and cov(S, C)."""
    c = 0.5 * (fzf + fzr) + distance * omega * omega
    gain = 2.0 * distance * omega
    var_c = 0.25 * (vzf + vzr) + gain * gain * var_omega
    cov = 0.5 * lever * (vzr - vzf)
    return c, var_c, cov


def _require_positive(name, value):
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be finite and > 0, got {value!r}')


def _bias_triple(name, bias):
    triple = tuple(float(b) for b in bias)
    if len(triple) != 3 or not all(math.isfinite(b) for b in triple):
        raise ValueError(f'{name} must be three finite values [x, y, z], got {bias!r}')
    return triple


class ClosedFormEstimator:
    """
    Closed-form inclination to the DEA from two accelerometers and a gyro, one sample at a time.

    geometry: an object with `sensor_distance` (l) and `sensor_baseline` (d), or an (l, d) pair;
    a geometry fault is a ValueError here, never later. Readings are body-frame [x, y, z]
    specific forces in m/s² and the pitch rate in rad/s; see the module docstring for formulas,
    variances and validity.
    """

    def __init__(self, geometry, gravity=9.81, centripetal_source='accelerometers',
                 min_g_tilde=2.0, gyro_bias=0.0, accel_bias=None, actuation=None):
        if actuation not in ACTUATIONS:
            raise ValueError(f'actuation must be one of {ACTUATIONS}, got {actuation!r}')
        # In acceleration mode the effort is the base force: β's still model predicts a_h
        # from it (estimate.GravityAngleFilter); θ needs no effort.
        self._force_actuated = actuation == 'acceleration'
        self._distance, self._baseline = geometry_lengths(geometry)
        self._lever = self._distance / self._baseline
        if centripetal_source not in CENTRIPETAL_SOURCES:
            raise ValueError(f'centripetal_source must be one of {CENTRIPETAL_SOURCES}, '
                             f'got {centripetal_source!r}')
        _require_positive('gravity', gravity)
        _require_positive('min_g_tilde', min_g_tilde)
        self._gyro_centripetal = centripetal_source == 'gyro'
        self._min_g_tilde = float(min_g_tilde)
        self._gravity_angle = GravityAngleFilter(gravity)
        self.set_gyro_bias(gyro_bias)
        self.set_accel_bias(*(accel_bias if accel_bias is not None else ((0, 0, 0),) * 2))
        self.reset()

    @property
    def gyro_bias(self):
        """Gyro bias b_g subtracted from the pitch rate, rad/s."""
        return self._gyro_bias

    @property
    def accel_bias(self):
        """Accelerometer biases (front [x, y, z], rear [x, y, z]) subtracted from the readings."""
        return self._front_bias, self._rear_bias

    def set_gyro_bias(self, bias):
        """Set the gyro bias b_g (rad/s), e.g. the mean rate over a rest period."""
        bias = float(bias)
        if not math.isfinite(bias):
            raise ValueError(f'gyro_bias must be finite, got {bias!r}')
        self._gyro_bias = bias

    def set_accel_bias(self, front_bias, rear_bias):
        """
        Set the accelerometer biases [x, y, z] (m/s²) subtracted from each reading.

        At rest both sensors read the same specific force, so half the mean difference
        front − rear, added to the front and subtracted from the rear bias, removes the
        differential bias that the gain l/d would turn into a θ error (1 mg ≈ 0.46° for l/d = 8).
        A common-mode bias needs a known θ to separate.
        """
        self._front_bias = _bias_triple('front_bias', front_bias)
        self._rear_bias = _bias_triple('rear_bias', rear_bias)

    def reset(self):
        """Forget the history: the stale-gyro rate integration, β and the learned gyro bias."""
        self._t = math.nan
        self._rate = math.nan
        self._rate_variance = math.nan
        self._omega_dot = math.nan
        self._gravity_angle.reset()

    def update(self, t, front, rear, gyro_rate, accel_variance, gyro_variance, gyro_valid=True,
               applied_effort=None):
        """
        Return the Estimate of one synchronized sample taken at time t (s).

        See update_fields for the arguments.
        """
        return Estimate(*self.update_fields(t, front, rear, gyro_rate, accel_variance,
                                            gyro_variance, gyro_valid, applied_effort))

    def update_fields(self, t, front, rear, gyro_rate, accel_variance, gyro_variance,
                      gyro_valid=True, applied_effort=None):
        """
        Return the fields of update's Estimate, in ESTIMATE_FIELDS order, as a tuple.

        accel_variance: scalar, per axis [x, y, z], per sensor [front, rear], or
        [[front x, y, z], [rear x, y, z]].
        gyro_rate and gyro_variance are ignored (may be None) when gyro_valid is False.
        applied_effort: the effort held over the interval that ends at t, None if unknown; used
        (by β) only with actuation 'acceleration', where it is the base force in N.
        Never raises on the values of a reading. A tuple, for estimators built on this one: a
        frozen dataclass costs about 4 us to build.
        """
        bx, by, bz = self._front_bias
        x, y, z = front
        fxf, fyf, fzf = float(x) - bx, float(y) - by, float(z) - bz
        bx, by, bz = self._rear_bias
        x, y, z = rear
        fxr, fyr, fzr = float(x) - bx, float(y) - by, float(z) - bz
        vxf, vyf, vzf, vxr, vyr, vzr = split_accel_variance(accel_variance)
        if gyro_valid:
            omega = float(gyro_rate) - self._gyro_bias
            gyro_ok = math.isfinite(omega)
            var_omega = float(gyro_variance)
            if not var_omega >= 0.0:
                var_omega = math.nan
        else:
            omega = var_omega = math.nan
            gyro_ok = False
        lever = self._lever
        omega_dot, var_omega_dot, s, var_s, cov_s_omega_dot, cov_c_omega_dot = sine_terms(
            lever, self._baseline, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)
        if gyro_ok and self._gyro_centripetal:
            c, var_c, cov = cosine_gyro(lever, self._distance, fzf, fzr, vzf, vzr,
                                        omega, var_omega)
        else:
            c, var_c, cov = cosine_accelerometers(lever, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)
        return self._finish(
            float(t), omega_dot, var_omega_dot, s, var_s, c, var_c, cov, omega, var_omega,
            cov_s_omega_dot, cov_c_omega_dot,
            None if applied_effort is None else float(applied_effort), gyro_ok,
            not math.isfinite(fxf + fyf + fzf + fxr + fyr + fzr),
            bool(gyro_valid) and not gyro_ok,
            not math.isfinite(vxf + vyf + vzf + vxr + vyr + vzr + (var_omega if gyro_ok else 0.0)),
            out_of_plane(fyf, vyf) | out_of_plane(fyr, vyr))

    def batch(self, t, front, rear, gyro_rate, accel_variance, gyro_variance, gyro_valid=True,
              applied_effort=None):
        """
        Run update over N samples in time order; return a dict of arrays keyed like Estimate.

        t: (N,); front, rear: (N, 3); gyro_rate, gyro_variance, gyro_valid: (N,) or scalars;
        accel_variance broadcastable to (N, 2, 3). The state carries over as with N calls of
        update, and the results are identical to them: the arithmetic is the same operator-only
        code on arrays, the rest runs per sample through the same method. 'status' is uint8,
        'message' an object array of str.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = t.size
        front = np.asarray(front, dtype=float).reshape(n, 3) - self._front_bias
        rear = np.asarray(rear, dtype=float).reshape(n, 3) - self._rear_bias
        fxf, fyf, fzf = front.T
        fxr, fyr, fzr = rear.T
        vxf, vyf, vzf, vxr, vyr, vzr = split_accel_variance(accel_variance, n)
        gyro_valid = np.broadcast_to(np.asarray(gyro_valid, dtype=bool), (n,))
        lever = self._lever
        with np.errstate(all='ignore'):
            omega = np.broadcast_to(np.asarray(gyro_rate, dtype=float), (n,)) - self._gyro_bias
            gyro_ok = gyro_valid & np.isfinite(omega)
            var_omega = np.broadcast_to(np.asarray(gyro_variance, dtype=float), (n,))
            var_omega = np.where(var_omega >= 0.0, var_omega, math.nan)
            omega_dot, var_omega_dot, s, var_s, cov_s_omega_dot, cov_c_omega_dot = sine_terms(
                lever, self._baseline, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)
            cosine = cosine_accelerometers(lever, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)
            if self._gyro_centripetal:
                cosine = [np.where(gyro_ok, g, a) for g, a in zip(cosine_gyro(
                    lever, self._distance, fzf, fzr, vzf, vzr, omega, var_omega), cosine)]
            c, var_c, cov = cosine
            bad_accel = ~np.isfinite(fxf + fyf + fzf + fxr + fyr + fzr)
            bad_variance = ~np.isfinite(vxf + vyf + vzf + vxr + vyr + vzr
                                        + np.where(gyro_ok, var_omega, 0.0))
            oop = out_of_plane(fyf, vyf) | out_of_plane(fyr, vyr)
        efforts = (np.full(n, None) if applied_effort is None
                   else np.asarray(applied_effort, dtype=float))
        columns = (t, omega_dot, var_omega_dot, s, var_s, c, var_c, cov, omega, var_omega,
                   cov_s_omega_dot, cov_c_omega_dot, efforts, gyro_ok, bad_accel,
                   gyro_valid & ~gyro_ok, bad_variance, oop)
        rows = list(map(self._finish, *(np.broadcast_to(a, (n,)).tolist() for a in columns)))
        return estimate_columns(rows)

    def _finish(self, t, omega_dot, var_omega_dot, s, var_s, c, var_c, cov, omega, var_omega,
                cov_s_omega_dot, cov_c_omega_dot, effort, gyro_ok, bad_accel, bad_gyro,
                bad_variance, oop):
        """Return the Estimate fields of one sample, in order (the per-sample part of both)."""
        nan = math.nan
        if bad_accel:
            omega_dot = var_omega_dot = nan
        theta_dot, theta_dot_variance = self._body_rate(t, omega, var_omega, gyro_ok,
                                                        omega_dot, var_omega_dot)
        free_fall = False
        if bad_accel:
            theta = g_tilde = var_theta = var_g = nan
        else:
            g2 = s * s + c * c
            g_tilde = math.sqrt(g2)
            var_g = (s * s * var_s + 2.0 * s * c * cov + c * c * var_c) / g2 if g2 > 0.0 else nan
            free_fall = g_tilde < self._min_g_tilde
            if free_fall:
                theta = var_theta = nan
            else:
                theta = math.atan2(s, c)
                var_theta = (c * c * var_s - 2.0 * s * c * cov + s * s * var_c) / (g2 * g2)
        # Without θ (free fall, a bad reading) β is only propagated with the rate.
        measured = (s, c, var_s, var_c, cov) if theta == theta else (nan,) * 5
        beta, var_beta = self._gravity_angle.update(
            t, *measured, theta_dot, theta_dot_variance,
            effort if self._force_actuated else None, omega_dot, var_omega_dot,
            cov_s_omega_dot, cov_c_omega_dot)
        status, message = classify(bad_accel, bad_gyro, bad_variance, free_fall, oop, gyro_ok,
                                   theta_dot == theta_dot)
        return (status, message, theta, theta_dot, omega_dot, g_tilde, beta - theta, beta,
                var_theta, theta_dot_variance, var_g, var_beta)

    def _body_rate(self, t, omega, var_omega, gyro_ok, omega_dot, var_omega_dot):
        """Return θ̇ and its variance: the gyro, or ω̇ integrated from it while it is stale."""
        dt = t - self._t
        self._t = t
        if gyro_ok:
            rate, variance = omega, var_omega
        elif dt > 0.0:
            rate = self._rate + 0.5 * (self._omega_dot + omega_dot) * dt
            variance = self._rate_variance + var_omega_dot * dt * dt
        else:
            rate = variance = math.nan
        self._rate, self._rate_variance, self._omega_dot = rate, variance, omega_dot
        return rate, variance
