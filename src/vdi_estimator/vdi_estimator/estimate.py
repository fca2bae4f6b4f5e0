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

# What the effort given to the estimators acts through (None: no effort, or unknown).
ACTUATIONS = (None, 'torque', 'acceleration')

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


def estimate_columns(rows):
    """
    Return Estimate field tuples (ESTIMATE_FIELDS order) as a dict of arrays (a batch's result).

    Tuples, not Estimates: a frozen dataclass costs about 4 us to build, a tenth of a set's
    estimate.
    """
    status, message, *values = zip(*rows) if rows else ((),) * len(ESTIMATE_FIELDS)
    out = {'status': np.array(status, dtype=np.uint8), 'message': np.array(message, dtype=object)}
    out.update((name, np.array(column, dtype=float))
               for name, column in zip(ESTIMATE_FIELDS[2:], values))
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
    """Base-acceleration models and regime switching of GravityAngleFilter."""

    start_accel_sd: float = 10.0      # m/s^2, bound of the sd of a_h at a start
    start_beta_sd: float = 0.5        # rad, prior sd of β at a start (a body starts near upright)
    still_accel_sd: float = 0.02      # m/s^2, stationary sd of a_h (or its model residual), still
    still_accel_time: float = 1.0     # s, its correlation time
    accel_walk: float = 0.01          # (m/s^2)^2/s, random walk of a_h while the base moves
    accel_time: float = 100.0         # s, mean-reversion time of a_h while the base moves
    jump_nis: float = 9.0             # normalized a_h innovation beyond which a_h jumps
    bias_sd: float = 1e-4             # rad/s, prior sd of the residual gyro bias (0.006 deg/s)
    bias_walk: float = 1e-10          # (rad/s)^2/s, gyro bias random walk
    to_moving_rate: float = 0.001     # 1/s, switching rate still -> moving base
    to_still_rate: float = 0.1        # 1/s, switching rate moving -> still base
    probability_floor: float = 1e-3   # neither model is ruled out (keeps its own state)
    branch_floor: float = 1e-9        # a sign-of-φ branch less likely than this is dropped
    max_gap: float = 0.5              # s, longer gaps (or a stamp that did not increase) restart
    force_gain_sd: float = 0.1        # 1/kg, prior sd of the force gain G_F (1 / total mass)
    lever_gain_sd: float = 2.0        # m, prior sd of the lever gain G_ψ (r_C m / total mass)
    force_memory: float = 300.0       # s, forgetting time of the force model's data
    force_select_sigmas: float = 5.0  # |ψ| in its noise sd from which a sample teaches G_ψ
    force_spread: float = 0.02        # relative sd of u, the force model's a_h (model error)
    # Wave base (a ship's heave and surge): a_h and a_z the derivatives of stationary velocities
    wave_accel_sd: float = 1.0        # m/s^2, stationary sd of a_h and of a_z
    wave_period: float = 4.0          # s, 2 pi / w0 of the velocity model (triple pole at -w0)
    wave_bias_sd: float = 1e-3        # rad/s, least prior sd of the bias when the model starts
    wave_wake: float = 0.5            # moving-base probability from which it runs in the shadow
    heave_sigmas: float = 6.0         # g - |f_O|, or its a_z, in noise sd that show a heave
    heave_accel: float = 0.5          # m/s^2, least |a_z| of the wave model that shows a heave
    to_wave_rate: float = 1e-4        # 1/s, switching rate to the wave base once shown
    from_wave_rate: float = 0.3       # 1/s, switching rate from it
    wave_floor: float = 1e-4          # probability floor of either; the wave model sleeps there


# Floors of the measurement variance, (m/s²)², and of the rate variance, (rad/s)²: about 1 µg
# and 1e-5 rad/s, far below any real sensor's noise; noise-free readings must not make the
# filter singular, nor let it trust the trapezoid rule (its error is ω̈ dt³ / 12 a step) beyond
# every measurement.
_MIN_VARIANCE = 1e-10
_MIN_RATE_VARIANCE = 1e-10


class GravityAngleFilter:
    """
    The body's angle β to gravity: propagated with the gyro, anchored by the specific force at O.

    State x = [β, b, a]: β̇ = ω − b exactly, whatever the base does (ω the body rate given, b a
    residual gyro bias, a random walk), a the base acceleration a_h. The measurement is the
    specific force at O in body axes, (S, C) = (g̃ sin θ, g̃ cos θ) of the closed form, which with
    a_z = 0 is f_O rotated by β:

        S = g sin β − a_h cos β,   C = g cos β + a_h sin β.

    Its world-vertical part S sin β + C cos β = g tells β with sensitivity g̃ sin φ: none at
    φ = 0. Its world-horizontal part C sin β − S cos β = a_h tells β with sensitivity g at every
    φ, if a_h is known. Two models of a_h run as an IMM (model probabilities from the likelihood
    of the 2-D innovation, Markov switching rates in `tuning`):

    - still base: a_h = u + e, e small and mean-reverting (`still_accel_sd`, `still_accel_time`):
      a complementary filter of the gyro against θ + atan(u / g). u = 0 unless the base force F
      is given (acceleration mode, `update(force=...)`), where u = G_F F + G_ψ ψ with
      ψ = ω² sin β − ω̇ cos β. With a rigid body on a base driven by F alone (base of any mass M,
      body of mass m, its centre of mass at r_C), (M + m) a_h + m r_C (ω̇ cos β − ω² sin β) = F:
      G_F = 1 / (M + m), G_ψ = m r_C / (M + m), learned online (see below), no plant parameter
      given. The noise ω̇ shares with S (the l ω̇ term) is part of the innovation covariance;
    - moving base: a_h a slow random walk (`accel_walk`, mean reversion `accel_time`) whose
      jumps (a normalized world-horizontal innovation above `jump_nis`) inflate var a_h to match;
      β is carried by the gyro and anchored by the vertical part, as far as g̃ sin φ allows.

    The bias b is learned by the still model only (a consider state of the moving one, where a_h
    trades against β). Its prior `bias_sd` is the residual after a calibration at rest
    (set_gyro_bias of the estimators), about a MEMS gyro's in-run bias stability: wider, it
    learns the noise of the closed loops' transients (their regulated angle 60 % worse); an
    uncalibrated bias far beyond it is still learned, within tens of seconds on a still base.

    Force model. G_F, G_ψ are the weighted least squares fit of a_h = C sin β − S cos β at the
    filter's β to F and ψ (forgetting time `force_memory`, a prior N(0, sd²) of
    `force_gain_sd`, `lever_gain_sd` that is not forgotten), taken while the sign of φ is decided.
    While a_h is large that β is anchored by the vertical part, so the fit learns from the
    transients and holds on a steady base. ψ's noise (from ω̇) enters the fit twice, in ψ² and
    correlated with a_h's own (the l ω̇ term): both known moments are subtracted, and only samples
    with |ψ| above `force_select_sigmas` of its noise teach G_ψ (otherwise the correction's noise
    would dominate). The fit's uncertainty, and `force_spread` of u for a plant that is not
    exactly this rigid body, are part of u's variance.

    Start (first sample, after `reset`, a gap above `max_gap`, a stamp that did not increase, or
    an unknown rate): the still model from β = θ + atan(u / g), the moving one from β = θ + φ
    with |φ| = acos(g / g̃). The sign of φ is not in the readings while the DEA is steady, so a
    branch (a full IMM) starts for each sign that keeps |β| < 90 deg (and one at a_h = 0 when
    |a_h| is within noise), weighted by a prior N(0, `start_beta_sd`²) on β (a body starts near
    upright) and then by the likelihood of every sample: once the DEA moves only the branch the
    gyro agrees with fits (a step of the DEA decides at its own sample, see `_correct`).
    Branches that meet merge; β and var β are the branch mixture's, so they say so while the sign
    is undecided. The learned bias and force model survive restarts, not `reset`. A sample
    without a usable measurement (NaN S or C, or variances) only propagates; without a usable
    rate β is unknown (NaN) until the next measurement.

    Wave base (a ship: heave and surge). The moving model reads a heave a_z as β (sensitivity
    g̃ sin φ: 1 m/s² at φ = 5° is 30°). A third model, one for the filter, has
    x = [β, b, v_h, a_h, j_h, v_z, a_z, j_z] with S = (g + a_z) sin β − a_h cos β,
    C = (g + a_z) cos β + a_h sin β: a_h and a_z are the derivatives of stationary velocities
    (a triple pole at 2π / `wave_period`, sd `wave_accel_sd`), so they have no response at zero
    frequency: β is anchored by the means of the specific force, as a single-IMU filter's is,
    and a gyro bias is observable (learned here). It runs in the shadow while the base moves
    and competes with the branch mixture once a heave shows (see `_wave_step`); while it is
    likely the a_z = 0 models take its β, b and a_h (IMM mixing), and β is the mixture of both.

    A model is a flat tuple (β, b, a, P_ββ, P_βb, P_βa, P_bb, P_ba, P_aa), the still model's a
    being its residual e; a branch is [log weight, still, moving, P(still), u of its still model].
    """

    def __init__(self, gravity, tuning=None):
        self._gravity = float(gravity)
        self._tuning = GravityTuning() if tuning is None else tuning
        self._wave_drift, self._wave_stationary = _wave_axis(self._tuning)
        self.reset()

    def reset(self):
        """Forget β, the learned gyro bias and the force model."""
        tun = self._tuning
        self._t = math.nan
        self._rate = math.nan
        self._branches = []
        self._bias, self._bias_variance = 0.0, tun.bias_sd ** 2
        # normal equations of the force model (M11, M12, M22, m1, m2), without the prior
        self._normal = (0.0, 0.0, 0.0, 0.0, 0.0)
        # G_F, G_ψ and their covariance (11, 12, 22)
        self._gains = (0.0, 0.0, tun.force_gain_sd ** 2, 0.0, tun.lever_gain_sd ** 2)
        self._dt_cache = (math.nan, None)
        self._wave_cache = (math.nan, None)
        # the wave model (None: asleep), its probability (0: in the shadow), and the time from
        # which the base counts as still
        self._wave, self._wave_p, self._wave_quiet = None, 0.0, math.nan
        self._wave_trusted = False

    @property
    def gyro_bias_estimate(self):
        """Residual gyro bias (rad/s) as currently estimated (0 before the first sample)."""
        return self._bias

    @property
    def force_gains(self):
        """G_F (1/kg) and G_ψ (m) of the force model as currently learned (0 before any)."""
        return self._gains[:2]

    def update(self, t, s, c, s_variance, c_variance, sc_covariance, rate, rate_variance,
               force=None, omega_dot=math.nan, omega_dot_variance=math.nan,
               s_omega_dot_covariance=0.0, c_omega_dot_covariance=0.0):
        """
        Return (β, var β) at time t from S, C, their covariance and the body rate (rad/s).

        force: the base force held over the interval that ends at t (N), None if unknown or not
        the actuation; with it, ω̇ (rad/s²), its variance and its covariances with S and C are
        the force model's (NaN ω̇: no force model for this sample).
        """
        tun = self._tuning
        dt = t - self._t
        self._t = t
        rate_ok = math.isfinite(rate) and rate_variance >= 0.0 and math.isfinite(rate_variance)
        measured = math.isfinite(s + c + s_variance + c_variance + sc_covariance) and (
            s * s + c * c > 0.0)
        previous, self._rate = self._rate, rate if rate_ok else math.nan
        if force is not None and math.isfinite(
                force + omega_dot + omega_dot_variance + s_omega_dot_covariance
                + c_omega_dot_covariance) and rate_ok:
            omega = rate - self._bias
            inputs = (force, omega * omega, omega_dot, omega_dot_variance,
                      s_omega_dot_covariance, c_omega_dot_covariance)
        else:
            inputs = None
        if self._branches and not (0.0 < dt <= tun.max_gap and rate_ok and previous == previous):
            self._branches = []
        if not self._branches:
            if not measured:
                return math.nan, math.nan
            self._start(s, c, s_variance, c_variance, sc_covariance, inputs)
            return self._output()
        # Trapezoid: β(t) − β(t − dt) is exact for a rate linear in time.
        mean_rate = 0.5 * (previous + rate)
        rate_variance = max(rate_variance, _MIN_RATE_VARIANCE)
        constants = self._constants(dt)
        signs = len(self._branches) > 1
        wave, share = self._wave, None
        if wave is not None:
            wave_constants = self._wave_constants(dt)
            wave = self._propagate_wave(*wave, constants, wave_constants, mean_rate,
                                        rate_variance)
            if self._wave_p:
                to_wave, from_wave = wave_constants[:2]
                nu = self._wave_p
                prior_wave = (1.0 - from_wave) * nu + to_wave * (1.0 - nu)
                # what the a_z = 0 models take from the wave model (IMM mixing)
                share = from_wave * nu / (1.0 - prior_wave)
        branches = []
        # per branch: its prior weight, models, P(still) and u before the update, P(still)
        # after it, and the best -2 log-likelihood and the likelihood sum (relative to it) of
        # the sample: the wave model's competitors
        rivals = []
        least = 1.0
        for branch in self._branches:
            weight, mu, still, moving = self._predict(branch, constants, mean_rate,
                                                      rate_variance)
            u = branch[4]
            if share is not None:
                still, moving = (_mix_in(model, wave, share, shift)
                                 for model, shift in ((still, u), (moving, 0.0)))
            prior = weight, still, moving, mu, u
            if measured:
                still, u, still_fit = self._correct(still, s, c, s_variance, c_variance,
                                                    sc_covariance, inputs, False, signs)
                moving, _, moving_fit = self._correct(moving, s, c, s_variance, c_variance,
                                                      sc_covariance, None, True, signs)
                if still_fit is None or moving_fit is None:
                    self._start(s, c, s_variance, c_variance, sc_covariance, inputs)
                    return self._output()
                # model probabilities from the likelihoods (-2 log of each, up to a constant)
                (still_fit, still_sign_fit), (moving_fit, moving_sign_fit) = still_fit, moving_fit
                best = min(still_fit, moving_fit)
                w_still = mu * math.exp(-0.5 * (still_fit - best))
                w_moving = (1.0 - mu) * math.exp(-0.5 * (moving_fit - best))
                total = w_still + w_moving
                if signs:
                    best = min(still_sign_fit, moving_sign_fit)
                    weight += math.log(mu * math.exp(-0.5 * (still_sign_fit - best))
                                       + (1.0 - mu) * math.exp(-0.5 * (moving_sign_fit - best))
                                       ) - 0.5 * best
                floor = tun.probability_floor
                mu = min(max(w_still / total, floor), 1.0 - floor)
                rivals.append(prior + (mu, best, total))
                if mu < least:
                    least = mu
            branches.append([weight, still, moving, mu, u])
        self._branches = self._prune(branches)
        beta, var_beta = self._output()
        if inputs is not None and measured and len(self._branches) == 1:
            self._learn_force_model(dt, beta, var_beta, s, c, s_variance, c_variance,
                                    sc_covariance, inputs)
        if measured and (wave is not None or 1.0 - least > tun.wave_wake):
            self._wave_step(wave, rivals, s, c, s_variance, c_variance, sc_covariance,
                            prior_wave if share is not None else 0.0)
        else:
            self._wave = wave
        if self._wave_p:
            x, p = self._wave
            nu = self._wave_p
            d = x[0] - beta
            return beta + nu * d, var_beta + nu * (p[0, 0] - var_beta) + nu * (1.0 - nu) * d * d
        return beta, var_beta

    def _wave_step(self, wave, rivals, s, c, var_s, var_c, cov, prior_wave):
        """
        Update the wave model and its probability against the a_z = 0 models (`rivals`).

        It runs in the shadow (no say in β) from the sample where the moving model becomes
        likely, started from the still model (the base was still until then, and the moving
        model takes a heave for β); it competes once a heave shows, in |f_O| below g (no a_h
        gives that with a_z = 0) or in its own a_z far from 0: its likelihood alone would
        let it win on bases it fits better but anchors worse (an oscillating a_h, a_z = 0).
        It is not restarted from the others (they would hand on their take of the heave), and
        sleeps at its floor or, in the shadow, once the base has been still for `wave_period`.
        """
        tun = self._tuning
        _, still, _, prior_mu, u, mu, _, _ = min(rivals, key=lambda r: r[5])  # most moving
        top = max(r[0] for r in rivals)
        fits = [r[6] - 2.0 * math.log(r[7]) for r in rivals]
        best = min(fits)
        old_fit = best - 2.0 * math.log(
            sum(math.exp(r[0] - top - 0.5 * (f - best)) for r, f in zip(rivals, fits))
            / sum(math.exp(r[0] - top) for r in rivals))
        if 1.0 - mu > tun.wave_wake:
            self._wave_quiet = self._t + tun.wave_period
        if wave is None:
            if 1.0 - mu <= tun.wave_wake:
                self._wave = None
                return
            wave = self._wake(still, u)
            # its a_z tells a heave only if it started on a still base: from a moving one its
            # β may be on the wrong side of θ (the sign of φ), and a_z makes up for that; its
            # β is then as unknown as at a start
            self._wave_trusted = prior_mu > 0.5
            if not self._wave_trusted:
                wave[1][0, 0] = max(wave[1][0, 0], tun.start_beta_sd ** 2)
        wave, fit = self._correct_wave(wave, s, c, var_s, var_c, cov)
        if fit is None:
            self._wave, self._wave_p = None, 0.0
            return
        self._wave = wave
        if prior_wave:
            best = min(fit, old_fit)
            w_wave = prior_wave * math.exp(-0.5 * (fit - best))
            nu = w_wave / (w_wave + (1.0 - prior_wave) * math.exp(-0.5 * (old_fit - best)))
            if nu <= tun.wave_floor:
                self._wave, self._wave_p = None, 0.0
            else:
                self._wave_p = min(nu, 1.0 - tun.wave_floor)
            return
        g2 = s * s + c * c
        excess = self._gravity - math.sqrt(g2)
        a_z, var_z = wave[0][6], wave[1][6, 6]
        if (excess > 0.0 and excess * excess * g2 > tun.heave_sigmas ** 2 * (
                s * s * var_s + 2.0 * s * c * cov + c * c * var_c)) or (
                self._wave_trusted and abs(a_z) > tun.heave_accel
                and a_z * a_z > tun.heave_sigmas ** 2 * var_z):
            self._wave_p = tun.wave_floor
        elif self._t > self._wave_quiet:
            self._wave = None  # the base has been still for a wave period

    def _constants(self, dt):
        """Return the switching probabilities, decays and a_h noises over dt (cached)."""
        cached_dt, constants = self._dt_cache
        if abs(dt - cached_dt) <= 1e-9 * dt:  # stamps k / rate differ in their last bits
            return constants
        tun = self._tuning
        decay = math.exp(-dt / tun.accel_time)
        still_decay = math.exp(-dt / tun.still_accel_time)
        constants = (1.0 - math.exp(-tun.to_moving_rate * dt),
                     1.0 - math.exp(-tun.to_still_rate * dt),
                     still_decay, tun.still_accel_sd ** 2 * (1.0 - still_decay * still_decay),
                     decay, 0.5 * tun.accel_walk * tun.accel_time * (1.0 - decay * decay),
                     tun.bias_walk * dt, dt)
        self._dt_cache = (dt, constants)
        return constants

    @staticmethod
    def _predict(branch, constants, rate, rate_variance):
        """Mix the branch's two models and propagate them over dt with the mean body rate."""
        weight, still, moving, mu, u = branch
        to_moving, to_still, still_decay, still_noise, decay, noise, walk, dt = constants
        prior = (1.0 - to_moving) * mu + to_still * (1.0 - mu)
        b0, g0, a0, q00, q01, q02, q11, q12, q22 = still
        a0 += u  # the still model's residual as a_h
        b1, g1, a1, r00, r01, r02, r11, r12, r22 = moving
        d0, d1, d2 = b0 - b1, g0 - g1, a0 - a1
        e00, e01, e02, e11, e12, e22 = d0 * d0, d0 * d1, d0 * d2, d1 * d1, d1 * d2, d2 * d2
        models = []
        # the still model's weight in the mixed start of each model, a_h's decay and noise there
        for w, f, q, shift in (((1.0 - to_moving) * mu / prior, still_decay, still_noise, u),
                               (to_moving * mu / (1.0 - prior), decay, noise, 0.0)):
            spread = w * (1.0 - w)
            beta = b1 + w * d0
            bias = g1 + w * d1
            a = a1 + w * d2 - shift
            pbb = r00 + w * (q00 - r00) + spread * e00
            pbg = r01 + w * (q01 - r01) + spread * e01
            pba = r02 + w * (q02 - r02) + spread * e02
            pgg = r11 + w * (q11 - r11) + spread * e11
            pga = r12 + w * (q12 - r12) + spread * e12
            paa = r22 + w * (q22 - r22) + spread * e22
            # β' = β + (ω − b) dt, b' = b, a' = f a
            models.append((beta + (rate - bias) * dt, bias, f * a,
                           pbb + dt * (dt * pgg - 2.0 * pbg) + rate_variance * dt * dt,
                           pbg - dt * pgg, f * (pba - dt * pga), pgg + walk, f * pga,
                           f * f * paa + q))
        return weight, prior, models[0], models[1]

    def _correct(self, model, s, c, var_s, var_c, cov, inputs, moving, signs):
        """
        Update one model with (S, C); return it, its u and -2 log-likelihoods of the sample.

        The log-likelihoods (of the model, and for the sign branches when `signs`, else 0) are
        up to a constant common to every model and branch; None when the innovation covariance
        is no longer positive definite (the caller restarts).
        """
        g = self._gravity
        beta, bias, a, pbb, pbg, pba, pgg, pga, paa = model
        sin_b, cos_b = math.sin(beta), math.cos(beta)
        u = du = 0.0
        if inputs is not None:
            force, omega2, omega_dot, var_omega_dot, cov_s, cov_c = inputs
            gain_f, gain_l, v11, v12, v22 = self._gains
            psi = omega2 * sin_b - omega_dot * cos_b
            u = gain_f * force + gain_l * psi
            du = gain_l * (omega2 * cos_b + omega_dot * sin_b)
            spread = self._tuning.force_spread * u
            var_u = force * (force * v11 + 2.0 * psi * v12) + psi * psi * v22 + spread * spread
            # S and C predicted carry u's ω̇ noise with weights j (correlated with theirs)
            j0 = gain_l * cos_b * cos_b
            j1 = -gain_l * cos_b * sin_b
            var_s += var_u * cos_b * cos_b + j0 * (j0 * var_omega_dot - 2.0 * cov_s)
            cov += -var_u * cos_b * sin_b + j0 * j1 * var_omega_dot - cov_s * j1 - cov_c * j0
            var_c += var_u * sin_b * sin_b + j1 * (j1 * var_omega_dot - 2.0 * cov_c)
        acc = a + u
        s_pred = g * sin_b - acc * cos_b
        c_pred = g * cos_b + acc * sin_b
        n0, n1 = s - s_pred, c - c_pred
        # rows of H over (β, a): (h00, −cos β) and (h10, sin β)
        h00 = c_pred - cos_b * du
        h10 = sin_b * du - s_pred
        jumped = False
        if moving:
            # A jump of a_h: its world-horizontal innovation far beyond its spread inflates
            # var a_h to match (covariance matching), so a_h follows within a sample.
            if signs:
                # nu_h is −cos φ δθ g̃ + sin φ δg̃; without its cross term it is the same for
                # mirrored sign branches (see sign_fit below), so the test cannot split them
                tangent, radial = (c * n0 - s * n1), (s * n0 + c * n1)
                phi_c, phi_s = (s * s_pred + c * c_pred) / g, (c * s_pred - s * c_pred) / g
                nu_h2 = (phi_c * phi_c * tangent * tangent + phi_s * phi_s * radial * radial
                         ) / ((s * s + c * c) * (phi_c * phi_c + phi_s * phi_s))
            else:
                nu_h2 = sin_b * n1 - cos_b * n0
                nu_h2 *= nu_h2
            spread = (cos_b * cos_b * var_s - 2.0 * sin_b * cos_b * cov + sin_b * sin_b * var_c
                      + paa + g * g * pbb)
            jumped = nu_h2 > self._tuning.jump_nis * spread
            if jumped:
                paa += nu_h2 - spread
        # P Hᵀ, one pair per state
        k00, k01 = pbb * h00 - pba * cos_b, pbb * h10 + pba * sin_b
        k10, k11 = pbg * h00 - pga * cos_b, pbg * h10 + pga * sin_b
        k20, k21 = pba * h00 - paa * cos_b, pba * h10 + paa * sin_b
        s00 = k00 * h00 - k20 * cos_b + var_s + _MIN_VARIANCE
        s01 = k01 * h00 - k21 * cos_b + cov
        s11 = k01 * h10 + k21 * sin_b + var_c + _MIN_VARIANCE
        det = s00 * s11 - s01 * s01
        if not (s00 > 0.0 and det > 1e-12 * s00 * s11):
            return model, u, None  # lost positive definiteness (rounding on absurd readings)
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det
        # gains K = P Hᵀ S⁻¹
        g00, g01 = k00 * i00 + k01 * i01, k00 * i01 + k01 * i11
        # the bias is a consider (Schmidt) state of the moving model: a moving base's a_h
        # trades against β there, and the bias would learn that trade
        g10, g11 = (0.0, 0.0) if moving else (k10 * i00 + k11 * i01, k10 * i01 + k11 * i11)
        g20, g21 = k20 * i00 + k21 * i01, k20 * i01 + k21 * i11
        # P − K H P; the cross terms with b take the other state's gain (Schmidt-consistent)
        updated = (beta + g00 * n0 + g01 * n1, bias + g10 * n0 + g11 * n1,
                   a + g20 * n0 + g21 * n1,
                   pbb - g00 * k00 - g01 * k01, pbg - g00 * k10 - g01 * k11,
                   pba - g00 * k20 - g01 * k21, pgg - g10 * k10 - g11 * k11,
                   pga - g20 * k10 - g21 * k11, paa - g20 * k20 - g21 * k21)
        # For the sign branches: the likelihood of the innovation's components along and across
        # the measured specific force (δθ g̃ and δg̃), without their correlation. Mirrored
        # branches (β and a_h of opposite sides of θ) predict the same θ, g̃ and variances but a
        # correlation of opposite sign, an artefact of linearizing at two points: with it the
        # branch weights random-walk apart while the readings cannot tell the sign.
        fit = n0 * (i00 * n0 + i01 * n1) + n1 * (i01 * n0 + i11 * n1) + math.log(det)
        sign_fit = 0.0
        if signs and jumped:
            # A jump is the one sample where the correlation is no artefact: with var a_h
            # inflated along the world horizontal of each branch, what a_h cannot explain is the
            # world-vertical innovation, which on the wrong branch is the mismatch of g̃ with the
            # a_h the new θ needs (a 23° DEA step: 1.6 m/s², some 30 sd of it and of g var β).
            sign_fit = fit
        elif signs:
            r2 = s * s + c * c
            tangent, radial = c * n0 - s * n1, s * n0 + c * n1
            var_t = c * c * s00 - 2.0 * s * c * s01 + s * s * s11
            var_r = s * s * s00 + 2.0 * s * c * s01 + c * c * s11
            sign_fit = tangent * tangent / var_t + radial * radial / var_r + math.log(
                var_t * var_r / (r2 * r2))
        return updated, u, (fit, sign_fit)

    def _wave_constants(self, dt):
        """Return the switching probabilities and one axis's (v, a, j) transition and noise."""
        cached_dt, constants = self._wave_cache
        if abs(dt - cached_dt) <= 1e-9 * dt:
            return constants
        tun = self._tuning
        w0 = 2.0 * math.pi / tun.wave_period
        # exp(A dt) = e^(−w0 dt) (I + N dt + N² dt² / 2) with N = A + w0 I nilpotent (see
        # _wave_axis); the noise is what keeps the stationary covariance.
        n = self._wave_drift + w0 * np.eye(3)
        f = math.exp(-w0 * dt) * (np.eye(3) + n * dt + n @ n * (0.5 * dt * dt))
        stationary = self._wave_stationary
        constants = (1.0 - math.exp(-tun.to_wave_rate * dt),
                     1.0 - math.exp(-tun.from_wave_rate * dt),
                     f, stationary - f @ stationary @ f.T)
        self._wave_cache = (dt, constants)
        return constants

    def _wake(self, still, u):
        """
        Return the wave model started from a still model before this sample's update.

        That is where the base still looked still (once the moving model wins, it has taken
        the heave for β). β and b are the still model's, a_h its u + e; the velocities, a_h,
        a_z and their rates are stationary; b's variance is at least `wave_bias_sd`², since the
        bias is observable here (a gyro drift is a ramp of the apparent a_h that a stationary
        velocity cannot follow).
        """
        x, p = _unpack(still)
        x[2] += u
        wave_x = np.zeros(8)
        wave_p = np.zeros((8, 8))
        wave_x[_COMMON] = x
        wave_p[:2, :2] = p[:2, :2]
        wave_p[1, 1] = max(wave_p[1, 1], self._tuning.wave_bias_sd ** 2)
        wave_p[2:5, 2:5] = wave_p[5:8, 5:8] = self._wave_stationary
        return wave_x, wave_p

    @staticmethod
    def _propagate_wave(x, c, constants, wave_constants, rate, rate_variance):
        """Return the wave model propagated over dt with the mean body rate."""
        walk, dt = constants[6:]
        f, q = wave_constants[2:4]
        transition = np.eye(8)
        transition[0, 1] = -dt
        transition[2:5, 2:5] = transition[5:8, 5:8] = f
        c = transition @ c @ transition.T
        c[0, 0] += rate_variance * dt * dt
        c[1, 1] += walk
        c[2:5, 2:5] += q
        c[5:8, 5:8] += q
        x = transition @ x
        x[0] += rate * dt
        return x, c

    def _correct_wave(self, model, s, c, var_s, var_c, cov):
        """
        Update the wave model with (S, C); return it and the sample's -2 log-likelihood.

        S = (g + a_z) sin β − a_h cos β, C = (g + a_z) cos β + a_h sin β. The bias is learned
        here (see `_wake`); the Joseph form keeps the covariance symmetric and positive.
        """
        x, p = model
        beta, a_h, a_z = x[0], x[3], x[6]
        sin_b, cos_b = math.sin(beta), math.cos(beta)
        vertical = self._gravity + a_z
        s_pred = vertical * sin_b - a_h * cos_b
        c_pred = vertical * cos_b + a_h * sin_b
        n = np.array([s - s_pred, c - c_pred])
        h = np.zeros((2, 8))
        h[0, 0], h[0, 3], h[0, 6] = c_pred, -cos_b, sin_b
        h[1, 0], h[1, 3], h[1, 6] = -s_pred, sin_b, cos_b
        ph = p @ h.T
        cov_n = h @ ph + np.array([[var_s + _MIN_VARIANCE, cov], [cov, var_c + _MIN_VARIANCE]])
        s00, s01, s11 = cov_n[0, 0], cov_n[0, 1], cov_n[1, 1]
        det = s00 * s11 - s01 * s01
        if not (s00 > 0.0 and det > 1e-12 * s00 * s11):
            return model, None
        inverse = np.array([[s11, -s01], [-s01, s00]]) / det
        gain = ph @ inverse
        kph = gain @ ph.T
        p = p - kph - kph.T + gain @ cov_n @ gain.T
        x = x + gain @ n
        # the same constant as `_correct`'s: the two compare
        return (x, 0.5 * (p + p.T)), float(n @ inverse @ n) + math.log(det)

    def _learn_force_model(self, dt, beta, var_beta, s, c, var_s, var_c, cov, inputs):
        """Add one sample to the force model's normal equations; solve them with the prior."""
        tun = self._tuning
        force, omega2, omega_dot, var_omega_dot, cov_s, cov_c = inputs
        sin_b, cos_b = math.sin(beta), math.cos(beta)
        a_h = c * sin_b - s * cos_b
        weight = 1.0 / (cos_b * cos_b * var_s - 2.0 * sin_b * cos_b * cov + sin_b * sin_b * var_c
                        + self._gravity ** 2 * var_beta + _MIN_VARIANCE)
        psi = omega2 * sin_b - omega_dot * cos_b
        forget = math.exp(-dt / tun.force_memory)
        m11, m12, m22, r1, r2 = self._normal
        m11 = forget * m11 + weight * force * force
        m12 = forget * m12 + weight * force * psi
        r1 = forget * r1 + weight * force * a_h
        m22 *= forget
        r2 *= forget
        var_psi = cos_b * cos_b * var_omega_dot
        if psi * psi > tun.force_select_sigmas ** 2 * var_psi:
            # E[ψ²] = ψ_true² + var ψ; E[ψ a_h] has the noise term cov(ψ, a_h)
            m22 += weight * (psi * psi - var_psi)
            r2 += weight * (psi * a_h - cos_b * (cos_b * cov_s - sin_b * cov_c))
        self._normal = (m11, m12, m22, r1, r2)
        a11 = m11 + tun.force_gain_sd ** -2
        a22 = m22 + tun.lever_gain_sd ** -2
        det = a11 * a22 - m12 * m12
        if det > 0.0 and a22 > 0.0:
            v11, v12, v22 = a22 / det, -m12 / det, a11 / det
            self._gains = (v11 * r1 + v12 * r2, v12 * r1 + v22 * r2, v11, v12, v22)

    def _prune(self, branches):
        """Drop the unlikely branches and those that met a likelier one; likeliest first."""
        if len(branches) == 1:
            branches[0][0] = 0.0
            return branches
        branches.sort(key=lambda b: -b[0])
        top = branches[0][0]
        floor = math.log(self._tuning.branch_floor)
        kept = []
        for branch in branches:
            # branches meet when their moving models do, within half a sd (still ones agree)
            moving = branch[2]
            if branch[0] - top < floor or any(
                    (moving[0] - k[2][0]) ** 2 < 0.25 * (moving[3] + k[2][3]) for k in kept):
                continue
            branch[0] -= top
            kept.append(branch)
        return kept

    def _start(self, s, c, var_s, var_c, cov, inputs):
        tun = self._tuning
        self._wave, self._wave_p = None, 0.0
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
        # the still model on the force model's a_h (0 without one)
        u = 0.0
        if inputs is not None:
            force, omega2, omega_dot = inputs[:3]
            gain_f, gain_l = self._gains[:2]
            u = gain_f * force + gain_l * (omega2 * math.sin(theta) - omega_dot * math.cos(theta))
        still = (theta + math.atan2(u, g), bias, 0.0, var_theta, 0.0, 0.0, var_bias, 0.0, 0.0)
        # Model probabilities: the stationary ones of the switching, times the likelihood of g̃:
        # g̃ − g ~ N(0, var g̃) on a still base; with a_h ~ N(0, σ²) the excess a_h² / 2g has
        # mean σ² / 2g and variance σ⁴ / 2g² on a moving one.
        excess = g_tilde - math.hypot(g, u)
        spread = tun.start_accel_sd ** 2 / (2.0 * g)
        moving_var = var_g + 2.0 * spread * spread
        misfit = (excess * excess / var_g + math.log(var_g)
                  - (excess - spread) ** 2 / moving_var - math.log(moving_var))
        odds = tun.to_still_rate / tun.to_moving_rate * math.exp(-0.5 * min(misfit, 700.0))
        mu = odds / (odds + 1.0)
        moving_p = (var_theta + slope * slope * var_a, 0.0, slope * var_a, var_bias, 0.0, var_a)
        # The sign of φ is not in one sample: a branch for each sign that leaves the body above
        # the ground; the gyro tells them apart as soon as the DEA moves (see _prune).
        branches = []
        for a in candidates:
            beta = theta + math.atan2(a, g)
            if abs(beta) < 0.5 * math.pi:
                # a body starts near upright: prior N(0, start_beta_sd²) on β
                prior = -0.5 * (beta / tun.start_beta_sd) ** 2
                branches.append([prior, still, (beta, bias, a, *moving_p), mu, u])
        if not branches:
            branches.append([0.0, still, (theta, bias, 0.0, *moving_p), mu, u])
        self._branches = self._prune(branches)

    def _output(self):
        """
        Return β and var β of the branch mixture; keep the likeliest branch's bias.

        While the sign of φ is undecided the mean lies between the branches and the variance
        covers both: β is honestly unknown to ± |φ| there.
        """
        if len(self._branches) == 1:  # inline _mixture: the steady case
            _, still, moving, mu, _ = self._branches[0]
            nu = 1.0 - mu
            d, e = still[0] - moving[0], still[1] - moving[1]
            self._bias = moving[1] + mu * e
            self._bias_variance = mu * still[6] + nu * moving[6] + mu * nu * e * e
            return moving[0] + mu * d, mu * still[3] + nu * moving[3] + mu * nu * d * d
        weights = [math.exp(b[0]) for b in self._branches]
        total = sum(weights)
        moments = [_mixture(b[1], b[2], b[3], 0, 3) for b in self._branches]
        beta = sum(w * m for w, (m, _) in zip(weights, moments)) / total
        var_beta = sum(w * (v + (m - beta) ** 2) for w, (m, v) in zip(weights, moments)) / total
        _, still, moving, mu, _ = self._branches[0]
        self._bias, self._bias_variance = _mixture(still, moving, mu, 1, 6)
        return beta, var_beta


# The wave model's states [β, b, v_h, a_h, j_h, v_z, a_z, j_z]: those it shares with the others.
_COMMON = [0, 1, 3]


def _wave_axis(tuning):
    """
    Return the drift matrix A and the stationary covariance of one wave axis's (v, a, j).

    v' = a, a' = j, j' = −w0³ v − 3 w0² a − 3 w0 j + white noise (a triple pole at −w0): v
    stationary, so a has no response at zero frequency, and a is smooth (a sample's step of a
    is j dt, not the noise's). The covariance solves A P + P Aᵀ + B Bᵀ = 0, scaled to
    var a = `wave_accel_sd`²; it depends on the tuning only.
    """
    w0 = 2.0 * math.pi / tuning.wave_period
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-w0 ** 3, -3.0 * w0 * w0, -3.0 * w0]])
    lyapunov = np.kron(np.eye(3), a) + np.kron(a, np.eye(3))
    drive = np.zeros((3, 3))
    drive[2, 2] = 1.0
    stationary = np.linalg.solve(lyapunov, -drive.ravel()).reshape(3, 3)
    stationary *= tuning.wave_accel_sd ** 2 / stationary[1, 1]
    return a, stationary


def _unpack(model):
    """Return the mean (3,) and covariance (3, 3) of a flat still or moving model."""
    beta, bias, a, pbb, pbg, pba, pgg, pga, paa = model
    return (np.array([beta, bias, a]),
            np.array([[pbb, pbg, pba], [pbg, pgg, pga], [pba, pga, paa]]))


def _pack(x, c):
    """Return the flat model of a mean (3,) and covariance (3, 3)."""
    return (float(x[0]), float(x[1]), float(x[2]), float(c[0, 0]), float(c[0, 1]),
            float(c[0, 2]), float(c[1, 1]), float(c[1, 2]), float(c[2, 2]))


def _mix_in(model, wave, share, shift):
    """Return a flat model mixed with the wave model's β, b and a_h (less shift) by share."""
    x, p = _unpack(model)
    wave_x, wave_p = wave
    y = wave_x[_COMMON]
    y[2] -= shift
    keep = 1.0 - share
    total = keep + share
    mean = (keep * x + share * y) / total
    cov = (keep * (p + np.outer(x - mean, x - mean))
           + share * (wave_p[np.ix_(_COMMON, _COMMON)] + np.outer(y - mean, y - mean))) / total
    return _pack(mean, cov)


def _mixture(still, moving, mu, i, ii):
    """Return the mean and variance of state i (variance at ii) of the two-model mixture."""
    mean0, mean1 = still[i], moving[i]
    d = mean0 - mean1
    return (mean1 + mu * d,
            mu * still[ii] + (1.0 - mu) * moving[ii] + mu * (1.0 - mu) * d * d)
