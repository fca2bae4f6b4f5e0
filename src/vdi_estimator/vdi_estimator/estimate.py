"""
Estimator output and the pieces every VDI estimator shares (pure Python and numpy, no rclpy).

`Estimate` carries the fields of vdi_msgs/Inclination. The helpers here are used by
`closed_form.py` and `fused.py` alike, so that both report the same statuses and messages:

- `geometry_lengths`: l and d from a Geometry-like object, a geometry fault is a ValueError.
- `split_accel_variance`: the per-axis variances of both accelerometers from a scalar, a per-axis
  triple or a (front, rear) pair of triples.
- `out_of_plane`: |f_y| far above its noise.
- `classify`: status and message from the validity flags of one sample.
- `GravityAngleFilter`: β, the body's angle to gravity, propagated with the gyro and anchored by
  the specific force at O (spec section 3c); φ = β − θ.
"""

from dataclasses import dataclass, fields
import math

import numpy as np

STATUS_OK = 0
STATUS_DEGRADED = 1
STATUS_INVALID = 2

MSG_NONFINITE_ACCEL = 'non-finite accelerometer reading'
MSG_NONFINITE_GYRO = 'non-finite gyro reading'
MSG_BAD_VARIANCE = 'invalid sensor variance (negative or non-finite)'
MSG_FREE_FALL = 'free fall: g_tilde below min_g_tilde'
MSG_OUT_OF_PLANE = 'out-of-plane motion: |f_y| far above its noise'
MSG_GYRO_STALE = 'gyro stale: theta_dot integrated from the accelerometers'
MSG_GYRO_STALE_NO_RATE = 'gyro stale: theta_dot unknown (no gyro rate to integrate from)'

# |f_y| counts as out-of-plane motion above OUT_OF_PLANE_SIGMAS sigma plus OUT_OF_PLANE_FLOOR:
# 6 sigma keeps false alarms below 1e-8 per sample; the floor (0.5 m/s^2, about 3 deg of roll at
# rest or 0.05 g of lateral acceleration) tolerates mounting misalignment and a small roll.
OUT_OF_PLANE_SIGMAS = 6.0
OUT_OF_PLANE_FLOOR = 0.5


@dataclass(frozen=True, slots=True)
class Estimate:
    """One inclination estimate: the fields of vdi_msgs/Inclination, SI units, angles in rad."""

    status: int
    message: str
    theta: float
    theta_dot: float
    theta_ddot: float
    g_tilde: float
    phi: float
    beta: float
    theta_variance: float
    theta_dot_variance: float
    g_tilde_variance: float
    beta_variance: float          # NaN while β is unknown


ESTIMATE_FIELDS = tuple(f.name for f in fields(Estimate))


def estimate_columns(estimates):
    """Return a list of Estimates as a dict of arrays keyed like Estimate (a batch's result)."""
    columns = {name: [getattr(e, name) for e in estimates] for name in ESTIMATE_FIELDS}
    out = {'status': np.array(columns.pop('status'), dtype=np.uint8),
           'message': np.array(columns.pop('message'), dtype=object)}
    out.update((name, np.array(values, dtype=float)) for name, values in columns.items())
    return out


def geometry_lengths(geometry):
    """
    Return (l, d) of a geometry; raise ValueError on a geometry fault.

    geometry is any object with `sensor_distance` (l) and `sensor_baseline` (d) attributes
    (`vdi_sim.sensors.Geometry`), or a (sensor_distance, sensor_baseline) pair. Both must be
    finite and positive.
    """
    if hasattr(geometry, 'sensor_distance'):
        lengths = (geometry.sensor_distance, geometry.sensor_baseline)
    else:
        lengths = tuple(geometry)
    for name, value in zip(('sensor_distance', 'sensor_baseline'), lengths):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'geometry fault: {name} must be finite and > 0, got {value!r}')
    return float(lengths[0]), float(lengths[1])


def split_accel_variance(accel_variance, n=None):
    """
    Return the per-axis variances (front x, y, z, rear x, y, z); negative ones become NaN.

    accel_variance is a scalar (every axis of both sensors), a per-axis [x, y, z] (both sensors),
    a per-sensor [front, rear] or [[front x, y, z], [rear x, y, z]]. With n given (a batch of n
    samples) it must broadcast to (n, 2, 3) and six arrays of shape (n,) are returned, otherwise
    six floats. NaN and inf pass through; callers flag them as a bad variance.
    """
    if n is None and isinstance(accel_variance, (int, float)):
        v = float(accel_variance)
        return (v if v >= 0.0 else math.nan,) * 6
    v = np.asarray(accel_variance, dtype=float)
    if n is None and v.shape == (2,):
        v = v[:, np.newaxis]
    v = np.broadcast_to(v, (2, 3) if n is None else (n, 2, 3))
    with np.errstate(invalid='ignore'):
        v = np.where(v >= 0.0, v, math.nan)
    if n is None:
        return tuple(v.ravel().tolist())
    return tuple(v[:, i, j] for i in range(2) for j in range(3))


def out_of_plane(f_y, variance_y):
    """
    Return whether |f_y| is far above its noise (floats or arrays, elementwise).

    True when |f_y| > OUT_OF_PLANE_SIGMAS * sigma_y + OUT_OF_PLANE_FLOOR, written without a
    square root so that it costs a few float operations; NaN inputs give False.
    """
    excess = abs(f_y) - OUT_OF_PLANE_FLOOR
    return (excess > 0.0) & (excess * excess > OUT_OF_PLANE_SIGMAS ** 2 * variance_y)


def classify(bad_accel, bad_gyro, bad_variance, free_fall, out_of_plane_motion, gyro_ok,
             rate_known):
    """
    Return (status, message) of one sample from its validity flags.

    The first INVALID reason wins (non-finite accelerometer, non-finite gyro, bad variance, free
    fall); otherwise the DEGRADED reasons (out-of-plane motion, stale gyro) are joined with '; '.
    rate_known tells whether theta_dot is still known while the gyro is stale.
    """
    if bad_accel:
        return STATUS_INVALID, MSG_NONFINITE_ACCEL
    if bad_gyro:
        return STATUS_INVALID, MSG_NONFINITE_GYRO
    if bad_variance:
        return STATUS_INVALID, MSG_BAD_VARIANCE
    if free_fall:
        return STATUS_INVALID, MSG_FREE_FALL
    if gyro_ok:
        if out_of_plane_motion:
            return STATUS_DEGRADED, MSG_OUT_OF_PLANE
        return STATUS_OK, ''
    stale = MSG_GYRO_STALE if rate_known else MSG_GYRO_STALE_NO_RATE
    if out_of_plane_motion:
        return STATUS_DEGRADED, MSG_OUT_OF_PLANE + '; ' + stale
    return STATUS_DEGRADED, stale


def specific_force(theta, theta_variance, g_tilde, g_tilde_variance):
    """
    Return S = g̃ sin θ, C = g̃ cos θ, var S, var C and cov(S, C), θ and g̃ independent.

    NaN in gives NaN out.
    """
    sin_t, cos_t = math.sin(theta), math.cos(theta)
    s, c = g_tilde * sin_t, g_tilde * cos_t
    return (s, c, sin_t * sin_t * g_tilde_variance + c * c * theta_variance,
            cos_t * cos_t * g_tilde_variance + s * s * theta_variance,
            sin_t * cos_t * g_tilde_variance - s * c * theta_variance)


@dataclass(frozen=True)
class GravityTuning:
    """Base-acceleration model and regime switching of GravityAngleFilter."""

    start_accel_sd: float = 10.0      # m/s^2, bound of the sd of a_h at a start
    start_beta_sd: float = 0.5        # rad, prior sd of β at a start (a body starts near upright)
    still_accel_sd: float = 0.02      # m/s^2, stationary sd of a_h on a still base
    still_accel_time: float = 1.0     # s, its correlation time
    accel_walk: float = 0.01          # (m/s^2)^2/s, random walk of a_h while the base moves
    accel_time: float = 100.0         # s, mean-reversion time of a_h while the base moves
    jump_nis: float = 9.0             # normalized a_h innovation beyond which a_h jumps
    bias_sd: float = 5e-5             # rad/s, initial uncertainty of the residual gyro bias
    bias_walk: float = 1e-10          # (rad/s)^2/s, gyro bias random walk
    to_moving_rate: float = 0.001     # 1/s, switching rate still -> moving base
    to_still_rate: float = 0.1        # 1/s, switching rate moving -> still base
    probability_floor: float = 1e-3   # neither model is ruled out (keeps its own state)
    branch_floor: float = 1e-9        # a sign-of-φ branch less likely than this is dropped
    max_gap: float = 0.5              # s, longer gaps (or a stamp that did not increase) restart


# Floors of the measurement variance, (m/s²)², and of the rate variance, (rad/s)²: about 1 µg
# and 1e-5 rad/s, far below any real sensor's noise; noise-free readings must not make the
# filter singular, nor let it trust the trapezoid rule (its error is ω̈ dt³ / 12 a step) beyond
# every measurement.
_MIN_VARIANCE = 1e-10
_MIN_RATE_VARIANCE = 1e-10


class GravityAngleFilter:
    """
    The body's angle β to gravity: propagated with the gyro, anchored by the specific force at O.

    State x = [β, b, a_h]: β̇ = ω − b exactly, whatever the base does (ω the body rate given, b a
    residual gyro bias, a random walk). The measurement is the specific force at O in body axes,
    (S, C) = (g̃ sin θ, g̃ cos θ) of the closed form, which with a_z = 0 is f_O rotated by β:

        S = g sin β − a_h cos β,   C = g cos β + a_h sin β.

    Its world-vertical part S sin β + C cos β = g tells β with sensitivity g̃ sin φ: none at
    φ = 0. Its world-horizontal part C sin β − S cos β = a_h tells β with sensitivity g only if
    a_h is modelled. Two models of a_h run as an IMM (model probabilities from the likelihood of
    the 2-D innovation, Markov switching rates in `tuning`):

    - still base: a_h small and mean-reverting (`still_accel_sd`, `still_accel_time`): a
      complementary filter of the gyro against θ, time constant about 20 s;
    - moving base: a_h a slow random walk (`accel_walk`, mean reversion `accel_time`) whose
      jumps (a normalized world-horizontal innovation above `jump_nis`) inflate var a_h to match;
      β is carried by the gyro and anchored by the vertical part, as far as g̃ sin φ allows.

    The bias prior `bias_sd` is the residual after a calibration at rest (set_gyro_bias of the
    estimators): in a closed loop that commands a_h itself the still model's anchor is slightly
    wrong, and a bias learned fast from it makes the loop drift (the acceleration loop's
    `upright` target did).

    Start (first sample, after `reset`, a gap above `max_gap`, a stamp that did not increase, or
    an unknown rate): the still model from β = θ, the moving one from β = θ + φ with
    |φ| = acos(g / g̃). The sign of φ is not in the readings while the DEA is steady, so a
    branch (a full IMM) starts for each sign that keeps |β| < 90 deg (and one at a_h = 0 when
    |a_h| is within noise), weighted by a prior N(0, `start_beta_sd`²) on β (a body starts near
    upright) and then by the likelihood of every sample: once the DEA moves only the branch the
    gyro agrees with fits. Branches that meet merge; β and var β are the branch mixture's, so
    they say so while the sign is undecided. The learned bias survives restarts, not `reset`.
    A sample without a usable measurement (NaN S or C, or variances) only propagates; without a
    usable rate β is unknown (NaN) until the next measurement.
    """

    def __init__(self, gravity, tuning=None):
        self._gravity = float(gravity)
        self._tuning = GravityTuning() if tuning is None else tuning
        self.reset()

    def reset(self):
        """Forget β and the learned gyro bias."""
        self._t = math.nan
        self._rate = math.nan
        self._branches = []
        self._bias, self._bias_variance = 0.0, self._tuning.bias_sd ** 2

    @property
    def gyro_bias_estimate(self):
        """Residual gyro bias (rad/s) as currently estimated (0 before the first sample)."""
        return self._bias

    def update(self, t, s, c, s_variance, c_variance, sc_covariance, rate, rate_variance):
        """Return (β, var β) at time t from S, C, their covariance and the body rate (rad/s)."""
        tun = self._tuning
        dt = t - self._t
        self._t = t
        rate_ok = math.isfinite(rate) and rate_variance >= 0.0 and math.isfinite(rate_variance)
        measured = math.isfinite(s + c + s_variance + c_variance + sc_covariance) and (
            s * s + c * c > 0.0)
        previous, self._rate = self._rate, rate if rate_ok else math.nan
        if self._branches and not (0.0 < dt <= tun.max_gap and rate_ok and previous == previous):
            self._branches = []
        if not self._branches:
            if not measured:
                return math.nan, math.nan
            self._start(s, c, s_variance, c_variance, sc_covariance)
        else:
            branches = []
            for weight, models, mu in self._branches:
                # Trapezoid: β(t) − β(t − dt) is exact for a rate linear in time.
                models, mu = self._predict(models, mu, dt, 0.5 * (previous + rate),
                                           rate_variance)
                if measured:
                    corrected = self._correct(models, mu, s, c, s_variance, c_variance,
                                              sc_covariance)
                    if corrected is None:
                        self._start(s, c, s_variance, c_variance, sc_covariance)
                        return self._output()
                    models, mu, log_likelihood = corrected
                    weight += log_likelihood
                branches.append([weight, models, mu])
            self._branches = self._prune(branches)
        return self._output()

    def _prune(self, branches):
        """Drop the unlikely branches and those that met a likelier one; likeliest first."""
        branches.sort(key=lambda b: -b[0])
        top = branches[0][0]
        kept = []
        for weight, models, mu in branches:
            # branches meet when their moving models do (the still ones always agree)
            (beta, _, _), p = models[1]
            if weight - top < math.log(self._tuning.branch_floor) or any(
                    (beta - k[1][1][0][0]) ** 2 < 0.01 * (p[0][0] + k[1][1][1][0][0])
                    for k in kept):
                continue
            kept.append([weight - top, models, mu])
        return kept

    def _start(self, s, c, var_s, var_c, cov):
        tun = self._tuning
        g = self._gravity
        g2 = s * s + c * c
        g_tilde = math.sqrt(g2)
        theta = math.atan2(s, c)
        var_theta = (c * c * var_s - 2.0 * s * c * cov + s * s * var_c) / (g2 * g2)
        var_g = max((s * s * var_s + 2.0 * s * c * cov + c * c * var_c) / g2, _MIN_VARIANCE)
        # |a_h| from a_h² = g̃² − g², var a_h = (g̃ / a_h)² var g̃; below 3 sigma of g̃ it is
        # within noise of 0: |a_h| up to the floor below is invisible in one sample. Then the
        # moving models start at a_h = 0 and at ±floor: at a_h = 0 alone the sign of a constant
        # a_h would be a saddle that noise, not the data, decides.
        floor = math.sqrt(6.0 * g_tilde * math.sqrt(var_g))
        magnitude = math.sqrt(max(g2 - g * g, 0.0))
        candidates = (magnitude, -magnitude) if magnitude > floor else (floor, 0.0, -floor)
        magnitude = max(magnitude, floor)
        var_a = min(tun.start_accel_sd ** 2, g2 * var_g / (magnitude * magnitude))
        slope = g / g2  # dφ/da
        bias, var_bias = self._bias, self._bias_variance
        still = ([theta, bias, 0.0],
                 [[var_theta, 0.0, 0.0], [0.0, var_bias, 0.0], [0.0, 0.0, 0.0]])
        moving_p = [[var_theta + slope * slope * var_a, 0.0, slope * var_a],
                    [0.0, var_bias, 0.0], [slope * var_a, 0.0, var_a]]
        # Model probabilities: the stationary ones of the switching, times the likelihood of g̃:
        # g̃ − g ~ N(0, var g̃) on a still base; with a_h ~ N(0, σ²) the excess a_h² / 2g has
        # mean σ² / 2g and variance σ⁴ / 2g² on a moving one.
        excess = g_tilde - g
        spread = tun.start_accel_sd ** 2 / (2.0 * g)
        moving_var = var_g + 2.0 * spread * spread
        misfit = (excess * excess / var_g + math.log(var_g)
                  - (excess - spread) ** 2 / moving_var - math.log(moving_var))
        odds = tun.to_still_rate / tun.to_moving_rate * math.exp(-0.5 * min(misfit, 700.0))
        mu = (odds / (odds + 1.0), 1.0 / (odds + 1.0))
        # The sign of φ is not in one sample: a branch for each sign that leaves the body above
        # the ground; the gyro tells them apart as soon as the DEA moves (see _prune).
        self._branches = []
        for a in candidates:
            phi = math.atan2(a, g)
            beta = theta + phi
            if abs(beta) < 0.5 * math.pi:
                moving = ([beta, bias, a], [row[:] for row in moving_p])
                # a body starts near upright: prior N(0, start_beta_sd²) on β
                prior = -0.5 * (beta / tun.start_beta_sd) ** 2
                self._branches.append([prior, [still, moving], mu])
        if not self._branches:
            self._branches.append([0.0, [still, ([theta, bias, 0.0], moving_p)], mu])
        self._branches = self._prune(self._branches)

    def _predict(self, models, mu, dt, rate, rate_variance):
        """Mix the two models and propagate them over dt with the mean body rate."""
        tun = self._tuning
        mu_still, mu_moving = mu
        to_moving = 1.0 - math.exp(-tun.to_moving_rate * dt)
        to_still = 1.0 - math.exp(-tun.to_still_rate * dt)
        prior = ((1.0 - to_moving) * mu_still + to_still * mu_moving,
                 to_moving * mu_still + (1.0 - to_still) * mu_moving)
        (x0, p0), (x1, p1) = models
        dx = [u - v for u, v in zip(x0, x1)]
        decay = math.exp(-dt / tun.accel_time)
        still_decay = math.exp(-dt / tun.still_accel_time)
        accel_noise = (tun.still_accel_sd ** 2 * (1.0 - still_decay * still_decay),
                       0.5 * tun.accel_walk * tun.accel_time * (1.0 - decay * decay))
        models = []
        # weight of the still model in the mixed start of model j, and a_h's decay in model j
        for j, (w0, f) in enumerate((((1.0 - to_moving) * mu_still / prior[0], still_decay),
                                     (to_moving * mu_still / prior[1], decay))):
            w1 = 1.0 - w0
            spread = w0 * w1
            (b, g, a) = [w0 * u + w1 * v for u, v in zip(x0, x1)]
            ((pbb, pbg, pba), (_, pgg, pga), (_, _, paa)) = [
                [w0 * u + w1 * v + spread * di * dk for u, v, dk in zip(r0, r1, dx)]
                for r0, r1, di in zip(p0, p1, dx)]
            # β' = β + (ω − b) dt, b' = b, a' = f a
            pbb += dt * (dt * pgg - 2.0 * pbg) + max(rate_variance, _MIN_RATE_VARIANCE) * dt * dt
            pbg -= dt * pgg
            pba = f * (pba - dt * pga)
            pga *= f
            paa = f * f * paa + accel_noise[j]
            pgg += tun.bias_walk * dt
            models.append(([b + (rate - g) * dt, g, f * a],
                           [[pbb, pbg, pba], [pbg, pgg, pga], [pba, pga, paa]]))
        return models, prior

    def _correct(self, models, mu, s, c, var_s, var_c, cov):
        """
        Update both models with (S, C); return them, their probabilities and the likelihood.

        The log-likelihood of the sample is up to a constant common to every branch. None when
        an innovation covariance is no longer positive definite (the caller restarts).
        """
        tun = self._tuning
        g = self._gravity
        updated, likelihood = [], []
        for j, ((b, bias, a), p) in enumerate(models):
            sin_b, cos_b = math.sin(b), math.cos(b)
            s_pred = g * sin_b - a * cos_b
            c_pred = g * cos_b + a * sin_b
            n0, n1 = s - s_pred, c - c_pred
            if j:
                # A jump of a_h: its world-horizontal innovation far beyond its spread inflates
                # var a_h to match (covariance matching), so a_h follows within a sample.
                nu_h = sin_b * n1 - cos_b * n0
                spread = (cos_b * cos_b * var_s - 2.0 * sin_b * cos_b * cov
                          + sin_b * sin_b * var_c + p[2][2] + g * g * p[0][0])
                if nu_h * nu_h > tun.jump_nis * spread:
                    p[2][2] += nu_h * nu_h - spread
            # rows of H over (β, a): (C, −cos β) and (−S, sin β); P Hᵀ for each state
            ph = [(pr[0] * c_pred - pr[2] * cos_b, -pr[0] * s_pred + pr[2] * sin_b) for pr in p]
            s00 = ph[0][0] * c_pred - ph[2][0] * cos_b + var_s + _MIN_VARIANCE
            s01 = ph[0][1] * c_pred - ph[2][1] * cos_b + cov
            s11 = -ph[0][1] * s_pred + ph[2][1] * sin_b + var_c + _MIN_VARIANCE
            det = s00 * s11 - s01 * s01
            if not (s00 > 0.0 and det > 1e-12 * s00 * s11):
                return None  # lost positive definiteness (rounding on absurd readings)
            i00, i01, i11 = s11 / det, -s01 / det, s00 / det
            gain = [(u * i00 + v * i01, u * i01 + v * i11) for u, v in ph]
            x = [v + k0 * n0 + k1 * n1 for v, (k0, k1) in zip((b, bias, a), gain)]
            p = [[pr[m] - k0 * ph[m][0] - k1 * ph[m][1] for m in range(3)]
                 for pr, (k0, k1) in zip(p, gain)]
            updated.append((x, p))
            # -2 log-likelihood of the sample
            likelihood.append(n0 * (i00 * n0 + i01 * n1) + n1 * (i01 * n0 + i11 * n1)
                              + math.log(det))
        best = min(likelihood)
        weights = [m * math.exp(-0.5 * (v - best)) for m, v in zip(mu, likelihood)]
        total = weights[0] + weights[1]
        still, moving = (max(w / total, tun.probability_floor) for w in weights)
        return (updated, (still / (still + moving), moving / (still + moving)),
                math.log(total) - 0.5 * best)

    def _output(self):
        """
        Return β and var β of the branch mixture; keep the likeliest branch's bias.

        While the sign of φ is undecided the mean lies between the branches and the variance
        covers both: β is honestly unknown to ± |φ| there.
        """
        weights = [math.exp(w) for w, _, _ in self._branches]
        total = sum(weights)
        moments = [_mixture(models, mu, 0) for _, models, mu in self._branches]
        beta = sum(w * m for w, (m, _) in zip(weights, moments)) / total
        var_beta = sum(w * (v + (m - beta) ** 2) for w, (m, v) in zip(weights, moments)) / total
        _, models, mu = self._branches[0]
        self._bias, self._bias_variance = _mixture(models, mu, 1)
        return beta, var_beta


def _mixture(models, mu, i):
    """Return the mean and variance of state i of the two-model mixture."""
    mu0, mu1 = mu
    (x0, p0), (x1, p1) = models
    mean0, mean1 = x0[i], x1[i]
    return (mu0 * mean0 + mu1 * mean1,
            mu0 * p0[i][i] + mu1 * p1[i][i] + mu0 * mu1 * (mean0 - mean1) ** 2)
