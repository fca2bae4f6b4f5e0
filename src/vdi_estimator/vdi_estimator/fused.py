"""
Fused VDI estimator (spec vdi-model.md section 3b): closed-form immunity, gyro quietness.

State x = [θ, ω, ω̇, j, b_g, c, g̃] (+ the effort gains G_ω, G_θ, see "Known effort"): inclination
to the DEA, body rate, body angular acceleration, its jerk, gyro bias, c = φ̇ the rate of the DEA,
and g̃. θ, ω, ω̇, j are a chain of integrators driven by white snap, θ̇ = ω − c. Measurements,
from ζ1 = f_front − f_rear and ζ2 = (f_front + f_rear)/2 (bias-corrected):

    ω_g = ω + b_g,   −ζ1z/d = ω̇,   −ζ2x = g̃ sin θ − l ω̇,   ζ2z = g̃ cos θ − l ω²

Regimes. Two extended Kalman filters on this state run as an interacting multiple model (IMM):

- steady DEA: c ≡ 0, so gyro integration pins θ and −ζ2x becomes a precise ω̇ sensor (long
  averaging); b_g is learned here, from the drift of θ;
- moving DEA: c is free (Ornstein-Uhlenbeck, `dea_rate_sd`, `dea_rate_time`), θ is measured
  afresh each sample; b_g is a consider (Schmidt) state, so a moving DEA cannot leak into it.

The model probabilities come from the likelihood of every innovation, with Markov switching
rates `to_moving_rate` and `to_steady_rate`; the output is the probability-weighted mix and its
covariance.

Update. Each model takes the four measurements in one joint update, linearized at its prediction
(S = H P Hᵀ + R inverted in 2x2 blocks: the rates' rows, then the ζ2 rows given them); its
likelihood is that of the joint innovation. Where l ω² is far from linear over the ω innovation
(l ν_ω² above the ζ2z noise sd) the ζ2 rows follow the rates' update instead, relinearized.

A normalized test on the ζ2 innovation tells a single slow drift (the IMM's job) from a step of
the base acceleration:

- DEA jump: when the −ζ2x innovation given the rates' rows exceeds `jump_nis` (in both models),
  θ and g̃ are measured afresh (means from the readings, covariance inflated and decorrelated)
  and the rate states are kept out of that update (a staged update: rates, then θ, g̃). While
  jumps follow each other (a DEA that moves within a few samples) the regime holds for
  `jump_hold` after the last one and ω̇, j are released, so that ω̇ follows −ζ1z/d instead of
  lagging behind the body model. After a jump the DEA is taken as steady.

Known effort. With `actuation` ('torque' or 'acceleration') and the effort held over each interval
(`applied_effort`, u_{k-1} at sample k), a step Δu of the effort at the start of the interval is
part of the model instead of a surprise: ω̇ steps by G_ω Δu (G_ω = 1/I_O in torque mode,
−r_C cos β / A in acceleration mode) and, in acceleration mode, θ steps by G_θ Δu, since the base
acceleration and so the DEA follow the force at once. G_ω and G_θ are states (random walks, learned
from the responses to the effort; no plant parameter is needed). Without the effort (None, or no
actuation) Δu = 0, and ω̇ steps nobody tells of (a controller's, every sample) are process noise
instead: white steps of ω̇ whose variance is the excess of the running mean of −ζ1z/d's second
difference² over `step_noise_ratio` times its noise's (see _match_step_noise). On a smooth motion
it is 0 and the filter is the one described above. An acceleration-mode loop needs the
actuation even untold: without it θ̇ is the filter's ω, whose bias is learned wrong there (see
Outputs).

Validity, statuses and messages are the closed form's: every sample also runs through a
ClosedFormEstimator with the same parameters. An INVALID sample is returned as the closed form
reports it, and the filter restarts from the closed form at the next valid one (the learned
gyro bias is kept). It also restarts after a time stamp that did not increase or a gap above
`max_gap`, on a non-finite covariance or a g̃ ≤ 0, and as soon as its θ is further from the
closed form's than `divergence_sigmas` of the closed form's noise. While the gyro is stale
(DEGRADED) ω is carried by the ω̇ measurements alone. centripetal_source only affects the closed
form (the restart values and the divergence test); the filter takes ω² from its own state.

Outputs: θ, theta_dot = ω (the body rate, bias-corrected, as the message defines it and the
acceleration law needs it; the rate of θ is ω − c, equal to it on a steady DEA), theta_ddot = ω̇,
g̃, and their variances from the IMM covariance; β and beta_variance are the closed form's (its
GravityAngleFilter, one per estimator, told the effort); φ = β − θ. In acceleration mode
theta_dot and its variance are the closed form's too (the gyro less the configured bias): there
every effort step moves the DEA, so the steady model's bias, learned from the drift of θ, is
learned wrong, and the filtered ω carries that error at the low frequencies the loop acts on
(measured in the acceleration loops: 0.04-0.06 deg/s of mean error, where the white gyro has
none; with it the fused loop holds θ 2-3x closer than the closed form's). Accelerometer noise is
taken as independent between axes and sensors (the −ζ1z/d, ζ2z correlation vanishes for equal
variances and is ignored).
"""

from dataclasses import dataclass
import math

import numpy as np

from vdi_estimator.closed_form import ClosedFormEstimator
from vdi_estimator.estimate import ACTUATIONS
from vdi_estimator.estimate import Estimate
from vdi_estimator.estimate import ESTIMATE_FIELDS
from vdi_estimator.estimate import geometry_lengths
from vdi_estimator.estimate import split_accel_variance
from vdi_estimator.estimate import STATUS_INVALID

# Indices of the state: θ, ω, ω̇, jerk, gyro bias b_g, DEA rate c = φ̇, g̃, the effort gains
# G_ω (RATE_GAIN) and G_θ (DEA_GAIN).
THETA, OMEGA, OMEGA_DOT, JERK, GYRO_BIAS, DEA_RATE, G_TILDE, RATE_GAIN, DEA_GAIN = range(9)
# State size per actuation: the effort gains RATE_GAIN (on ω̇) and DEA_GAIN (on θ) only where
# they act.
_SIZES = {None: 7, 'torque': 8, 'acceleration': 9}
# Floor of every measurement variance, (m/s²)² or (rad/s)²: far below any real sensor's.
_MIN_VARIANCE = 1e-12
# The Estimate fields from theta on: those of the filter's output.
_FILTERED = ESTIMATE_FIELDS[ESTIMATE_FIELDS.index('theta'):]
# States corrected at a jump (the others are consider states there).
_KEEP_JUMP = np.array([1.0, 0, 0, 0, 0, 0, 1, 0, 0])


def _jump_masks(size):
    """
    Return the masks (n,) of the state and (n, n) of the covariance updates at a jump.

    Consider (Schmidt) states keep their means while their covariance stays consistent:
    P -= s k kᵀ - s k_c k_cᵀ with k_c the gain of the consider states, i.e. the entries of two
    consider states keep their values. At a jump they are every state but θ and g̃.
    """
    keep = _KEEP_JUMP[:size]
    held = 1.0 - keep
    return keep, 1.0 - held[:, None] * held[None, :]


# _JUMP_MASKS[size]: the masks of _jump_masks
_JUMP_MASKS = {size: _jump_masks(size) for size in (7, 8, 9)}
# Model probabilities (steady, moving) after a DEA jump: the DEA is taken as steady (a square
# wave steps between steady levels).
_AFTER_JUMP = (0.99, 0.01)
# P is made symmetric again every so many samples (and after a jump, where it is inflated and
# collapses): in between its asymmetry grows by rounding only (cheaper than every sample).
_SYMMETRIZE_EVERY = 8
# A second difference² of −ζ1z/d counts in the step noise up to this many times its noise
# variance (5 sd): the edges of a fast DEA move it far more, for a few samples only.
_STEP_CLIP = 25.0
# Variance of an absent measurement row (h = 0, ν = 0): it then adds nothing to the update or the
# likelihood.
_ABSENT_VARIANCE = 1.0


def _row_template(size, gyro_row, omega_dot_row):
    """Return H (2, 4, n) of ω_g, −ζ1z/d, −ζ2x, ζ2z with only its constant entries (ζ2 rows 0)."""
    h = np.zeros((2, 4, size))
    if gyro_row:
        h[:, 0, OMEGA] = h[:, 0, GYRO_BIAS] = 1.0
    if omega_dot_row:
        h[:, 1, OMEGA_DOT] = 1.0
    return h


# The rows of a full update: ω_g, −ζ1z/d, −ζ2x, ζ2z all present.
_EVERY_ROW = (True, True, True, True)
# Entries (model, row, state) of the −ζ2x and ζ2z rows that depend on the state, as _solve
# lists their values.
_ZETA2_ENTRIES = (np.repeat([0, 1], 6), np.tile([2, 2, 2, 3, 3, 3], 2),
                  np.tile([THETA, OMEGA_DOT, G_TILDE, THETA, OMEGA, G_TILDE], 2))


class _Workspace:
    """
    The arrays a filter cycle writes in place, and their views, made once per estimator.

    With matrices this small, making an array or a view costs as much as the arithmetic on it.
    """

    def __init__(self, n):
        # the terms the IMM mixes: both models, as [P; xᵀ], and the spread of their means (its
        # x row 0); P and x are views
        self.terms = np.zeros((3, n + 1, n))
        self.terms_flat = self.terms.reshape(3, (n + 1) * n)
        self.models = self.terms[:2]
        self.p, self.x = self.models[:, :n], self.models[:, n]
        self.x_steady, self.x_moving = self.x
        self.spread = self.terms[2, :n]
        self.dx = np.empty(n)
        self.dx_column = self.dx[:, None]
        self.weights = np.empty((2, 3))
        self.weights_flat = self.weights.reshape(6)
        self.mixed = np.empty((2, n + 1, n))
        self.mixed_flat = self.mixed.reshape(2, (n + 1) * n)
        self.left = np.empty((2, n + 1, n))
        # H P, its transpose P Hᵀ, S, [S⁻¹ | S⁻¹ν], P Hᵀ [S⁻¹ | S⁻¹ν] = [K | K ν], K H P
        self.hp = np.empty((2, 4, n))
        self.ph = self.hp.transpose(0, 2, 1)
        self.innovation_covariance = np.empty((2, 4, 4))
        self.solved = np.empty((2, 4, 5))
        self.solved_flat = self.solved.reshape(40)
        self.gain = np.empty((2, n, 5))
        self.kalman_gain, self.step = self.gain[:, :, :4], self.gain[:, :, 4]
        self.reduction = np.empty((2, n, n))
        self.zeta2_entries = np.ravel_multi_index(_ZETA2_ENTRIES, (2, 4, n))

    def __deepcopy__(self, memo):
        """Return a workspace of its own holding these models (a copied view is detached)."""
        copy = _Workspace(self.p.shape[2])
        copy.models[:] = self.models
        return copy


@dataclass(frozen=True)
class FusedTuning:
    """Noise model and regime thresholds of FusedEstimator (tuned on seeds 0-9, see bench)."""

    snap_density: float = 300.0       # (rad/s^4)^2/Hz, white snap driving θ, ω, ω̇, j
    jerk_sd: float = 100.0            # rad/s^3, initial jerk uncertainty
    bias_sd: float = 0.01             # rad/s, initial gyro bias uncertainty
    bias_walk: float = 1e-10          # (rad/s)^2/s, gyro bias random walk
    dea_rate_sd: float = 0.2          # rad/s, stationary sd of φ̇ in the moving model
    dea_rate_time: float = 1.0        # s, correlation time of φ̇ in the moving model
    g_tilde_walk: float = 10.0        # (m/s^2)^2/s, g̃ random walk
    to_moving_rate: float = 0.0005    # 1/s, IMM switching rate steady -> moving
    to_steady_rate: float = 0.05      # 1/s, IMM switching rate moving -> steady
    probability_floor: float = 1e-6   # neither model is ever ruled out
    jump_nis: float = 20.0            # normalized −ζ2x innovation that starts a jump (4.5 sigma)
    jump_nis_continue: float = 2.0    # ... that continues one
    jump_hold: float = 0.02           # s, jump regime kept after a run of jumps
    jump_theta_sd: float = 0.1        # rad, θ prior at a jump
    jump_g_tilde_sd: float = 1.0      # m/s^2, g̃ prior at a jump
    jump_release: float = 1e6         # ω̇ variance added in a run of jumps, x var(−ζ1z/d)
    jump_release_nis: float = 9.0     # ... or at a single jump whose −ζ1z/d innovation is larger
    divergence_sigmas: float = 8.0    # |θ − θ_closed_form| in its sigma that means divergence
    max_gap: float = 0.5              # s, longer gaps restart the filter
    effort_gain_sd: float = 0.1       # ω̇ step per effort step (1/I_O, r_C cos β / A), prior sd
    effort_gain_walk: float = 1e-3    # its random walk, per s (units² of the gain)
    dea_gain_sd: float = 0.02         # θ step per effort step (acceleration mode), prior sd
    dea_gain_walk: float = 1e-4       # its random walk, per s
    effort_gain_spread: float = 0.1   # relative sd of an effort step's effect (gain nonlinearity)
    step_noise_time: float = 1.0      # s, memory of the spread of −ζ1z/d's second differences
    step_noise_ratio: float = 1.5     # that spread over the noise's above which it is ω̇ steps


def _measurements(baseline, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr):
    """
    Return −ζ1z/d, −ζ2x, ζ2z and their variances (operators only: floats and arrays alike).

    The variances are floored at _MIN_VARIANCE: noise-free readings must not make the filter
    divide by zero.
    """
    omega_dot = (fzr - fzf) / baseline
    sine = -0.5 * (fxf + fxr)
    cosine = 0.5 * (fzf + fzr)
    floor = _MIN_VARIANCE
    return (omega_dot, sine, cosine, (vzf + vzr + floor) / (baseline * baseline),
            0.25 * (vxf + vxr) + floor, 0.25 * (vzf + vzr) + floor)


def _chain_noise(dt, density):
    """Return the 4x4 process noise of θ, ω, ω̇, j driven by white snap of this density."""
    q = np.empty((4, 4))
    for i in range(4):
        for k in range(4):
            a, b = 3 - i, 3 - k
            n = a + b + 1
            q[i, k] = density * dt ** n / (n * math.factorial(a) * math.factorial(b))
    return q


class FusedEstimator:
    """
    Joint-filter inclination to the DEA; same interface as ClosedFormEstimator.

    geometry, gravity, centripetal_source, min_g_tilde, gyro_bias, accel_bias: as for
    ClosedFormEstimator (gyro_bias is the prior of the estimated bias). tuning: a FusedTuning.
    actuation: None, 'torque' or 'acceleration', what the applied_effort of update and batch
    acts through. See the module docstring for the model, the regimes and the validity handling.
    """

    def __init__(self, geometry, gravity=9.81, centripetal_source='accelerometers',
                 min_g_tilde=2.0, gyro_bias=0.0, accel_bias=None, tuning=None, actuation=None):
        if actuation not in ACTUATIONS:
            raise ValueError(f'actuation must be one of {ACTUATIONS}, got {actuation!r}')
        self._size = _SIZES[actuation]
        # Estimate fields from theta on (_FILTERED) where the closed form's are kept, and those
        # the filter replaces, by their index in _FILTERED (see the docstring).
        kept = ('theta_dot', 'theta_dot_variance') if actuation == 'acceleration' else ()
        self._kept = tuple(i for i, name in enumerate(_FILTERED) if name in kept)
        self._replaced = tuple((i, name) for i, name in enumerate(_FILTERED) if name not in kept)
        self._closed = ClosedFormEstimator(geometry, gravity, centripetal_source, min_g_tilde,
                                           gyro_bias, accel_bias, actuation)
        self._distance, self._baseline = geometry_lengths(geometry)
        self._tuning = FusedTuning() if tuning is None else tuning
        self._noise_dt = self._transition_dt = math.nan
        # H with its constant entries, by (gyro row present, −ζ1z/d row present); _solve
        # writes the others
        self._row_templates = {(a, b): _row_template(self._size, a, b) for a in (False, True)
                               for b in (False, True)}
        self._work = _Workspace(self._size)
        self.reset()

    @property
    def gyro_bias(self):
        """Gyro bias prior b_g (rad/s), as set; the running estimate is gyro_bias_estimate."""
        return self._closed.gyro_bias

    @property
    def gyro_bias_estimate(self):
        """Gyro bias (rad/s) as currently estimated by the filter."""
        return self._bias

    @property
    def accel_bias(self):
        """Accelerometer biases (front [x, y, z], rear [x, y, z]) subtracted from the readings."""
        return self._closed.accel_bias

    @property
    def steady_probability(self):
        """Probability of the steady-DEA model after the last sample (NaN before the first)."""
        return self._mu[0] if self._filtering else math.nan

    def set_gyro_bias(self, bias):
        """Set the gyro bias b_g (rad/s) and restart the filter from it at the next sample."""
        self._closed.set_gyro_bias(bias)
        self._bias = self._closed.gyro_bias
        self._bias_variance = self._tuning.bias_sd ** 2
        self._filtering = False

    def set_accel_bias(self, front_bias, rear_bias):
        """Set the accelerometer biases [x, y, z] (m/s²); the filter restarts at the next one."""
        self._closed.set_accel_bias(front_bias, rear_bias)
        self._filtering = False

    def reset(self):
        """Forget the history, the learned gyro bias included (back to gyro_bias)."""
        self._closed.reset()
        self._bias = self._closed.gyro_bias
        self._bias_variance = self._tuning.bias_sd ** 2
        self._gains = (0.0, 0.0)
        self._gain_variances = (self._tuning.effort_gain_sd ** 2, self._tuning.dea_gain_sd ** 2)
        self._effort = None
        # the last two −ζ1z/d, the running means of its second difference² and of that
        # difference's noise variance, and the ω̇ step noise from them (see _match_step_noise)
        self._omega_dots = ()
        self._step_fit = (0.0, 0.0)
        self._step_noise = 0.0
        self._filtering = False
        self._t = math.nan

    def update(self, t, front, rear, gyro_rate, accel_variance, gyro_variance, gyro_valid=True,
               applied_effort=None):
        """
        Return the Estimate of one synchronized sample taken at time t (s).

        Arguments as for ClosedFormEstimator.update; never raises on the values of a reading.
        applied_effort: the effort held over the interval that ends at t (N m in torque mode, N
        in acceleration mode), None if unknown; used only with an actuation.
        """
        closed = self._closed.update_fields(t, front, rear, gyro_rate, accel_variance,
                                            gyro_variance, gyro_valid, applied_effort)
        status, message, theta, _, _, g_tilde, _, beta, var_theta, _, var_g, var_beta = closed
        if status == STATUS_INVALID:
            self._filtering = False
            self._effort_step(applied_effort)
            return Estimate(*closed)
        (bxf, _, bzf), (bxr, _, bzr) = self._closed.accel_bias
        vxf, _, vzf, vxr, _, vzr = split_accel_variance(accel_variance)
        z = _measurements(self._baseline, float(front[0]) - bxf,
                          float(front[2]) - bzf, float(rear[0]) - bxr, float(rear[2]) - bzr,
                          vxf, vzf, vxr, vzr)
        gyro = (float(gyro_rate), max(float(gyro_variance), _MIN_VARIANCE)) if gyro_valid else None
        fields = self._step(float(t), gyro, self._effort_step(applied_effort), *z, theta,
                            var_theta, g_tilde, var_g, beta, var_beta)
        for i in self._kept:
            fields[i] = closed[2 + i]
        return Estimate(status, message, *fields)

    def batch(self, t, front, rear, gyro_rate, accel_variance, gyro_variance, gyro_valid=True,
              applied_effort=None):
        """
        Run update over N samples in time order; return a dict of arrays keyed like Estimate.

        Arguments and result as for ClosedFormEstimator.batch, applied_effort (N,), a scalar or
        None; the results are identical to N calls of update (the same operator-only arithmetic
        on arrays, then the same per-sample filter step).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = t.size
        closed = self._closed.batch(t, front, rear, gyro_rate, accel_variance, gyro_variance,
                                    gyro_valid, applied_effort)
        front_bias, rear_bias = self._closed.accel_bias
        front = np.asarray(front, dtype=float).reshape(n, 3) - front_bias
        rear = np.asarray(rear, dtype=float).reshape(n, 3) - rear_bias
        vxf, _, vzf, vxr, _, vzr = split_accel_variance(accel_variance, n)
        with np.errstate(all='ignore'):
            z = _measurements(self._baseline, front[:, 0], front[:, 2],
                              rear[:, 0], rear[:, 2], vxf, vzf, vxr, vzr)
        columns = [np.broadcast_to(np.asarray(a, dtype=float), (n,)).tolist() for a in (
            t, gyro_rate if gyro_rate is not None else math.nan, gyro_variance
            if gyro_variance is not None else math.nan, *z, closed['theta'],
            closed['theta_variance'], closed['g_tilde'], closed['g_tilde_variance'],
            closed['beta'], closed['beta_variance'])]
        valid = np.broadcast_to(np.asarray(gyro_valid, dtype=bool), (n,)).tolist()
        efforts = ([None] * n if applied_effort is None else
                   np.broadcast_to(np.asarray(applied_effort, dtype=float), (n,)).tolist())
        invalid = (closed['status'] == STATUS_INVALID).tolist()
        out = {name: closed[name].copy() for name in ESTIMATE_FIELDS}
        for k, row in enumerate(zip(*columns)):
            effort_step = self._effort_step(efforts[k])
            if invalid[k]:
                self._filtering = False
                continue
            gyro = (row[1], max(row[2], _MIN_VARIANCE)) if valid[k] else None
            fields = self._step(row[0], gyro, effort_step, *row[3:])
            for i, name in self._replaced:
                out[name][k] = fields[i]
        return out

    def _effort_step(self, effort):
        """Return the change of the applied effort since the last sample (0 if unknown)."""
        if self._size == 7:
            return 0.0
        effort = None if effort is None or not math.isfinite(effort) else float(effort)
        last, self._effort = self._effort, effort
        return 0.0 if effort is None or last is None else effort - last

    def _step(self, t, gyro, effort_step, omega_dot, sine, cosine, var_omega_dot, var_sine,
              var_cosine, cf_theta, cf_theta_variance, cf_g_tilde, cf_g_tilde_variance, beta,
              beta_variance):
        """Filter one valid sample; return the Estimate fields from theta on (a list)."""
        tun = self._tuning
        dt = t - self._t
        self._t = t
        if self._filtering and 0.0 < dt <= tun.max_gap and self._filter(
                dt, gyro, effort_step, omega_dot, sine, cosine, var_omega_dot, var_sine,
                var_cosine):
            out = self._combine()
            # The closed form is unbiased: a filter further from it than divergence_sigmas of
            # its noise has diverged (or is non-finite, or has lost g̃ > 0).
            off = out[0] - cf_theta
            if off * off <= tun.divergence_sigmas ** 2 * cf_theta_variance and out[11]:
                self._bias, self._bias_variance = out[7:9]
                self._gains, self._gain_variances = out[9:11]
                return self._output(out, beta, beta_variance)
        # (re)start: no filter yet, a gap, or a filter that failed or diverged
        self._start(gyro, omega_dot, var_omega_dot, cf_theta, cf_theta_variance, cf_g_tilde,
                    cf_g_tilde_variance)
        return self._output(self._combine(), beta, beta_variance)

    @staticmethod
    def _output(combined, beta, beta_variance):
        """
        Return the Estimate fields from theta on (a list); β is the closed form's, φ = β − θ.

        The closed form's GravityAngleFilter is fed its specific force and the gyro less the
        configured bias, both white, unlike the filtered θ, g̃, ω; the fused filter's learned
        bias is not used: it is unobservable while the DEA moves, and learned wrong there.
        """
        theta, omega, omega_dot, g_tilde, var_theta, var_omega, var_g = combined[:7]
        return [theta, omega, omega_dot, g_tilde, beta - theta, beta, var_theta, var_omega,
                var_g, beta_variance]

    def _start(self, gyro, omega_dot, var_omega_dot, theta, var_theta, g_tilde, var_g):
        """(Re)start both models from the closed form, keeping the learned gyro bias."""
        tun = self._tuning
        if gyro is not None:
            omega, var_omega = gyro[0] - self._bias, gyro[1] + self._bias_variance
        else:
            omega, var_omega = 0.0, 1.0
        n = self._size
        x = np.array([theta, omega, omega_dot, 0.0, self._bias, 0.0, g_tilde, *self._gains][:n])
        p = np.diag([var_theta, var_omega, var_omega_dot, tun.jerk_sd ** 2, self._bias_variance,
                     0.0, var_g, *self._gain_variances][:n])
        if gyro is not None:
            p[OMEGA, GYRO_BIAS] = p[GYRO_BIAS, OMEGA] = -self._bias_variance
        # θ of the closed form contains l ω̇ from the same −ζ1z/d: correlated with ω̇ (var θ is
        # at least that term's share, also for noise-free readings).
        gain = math.cos(theta) / g_tilde * self._distance
        p[THETA, OMEGA_DOT] = p[OMEGA_DOT, THETA] = gain * var_omega_dot
        p[THETA, THETA] = max(var_theta, gain * gain * var_omega_dot)
        work = self._work
        work.p[:] = p
        work.x[:] = x
        self._filtering = True
        rates = tun.to_moving_rate + tun.to_steady_rate
        self._mu = (tun.to_steady_rate / rates, tun.to_moving_rate / rates)
        self._jumps = self._samples = 0
        self._omega_dots = ()
        self._in_jump = self._released = False
        self._jump_until = -math.inf

    def _transition(self, dt, effort_step):
        """
        Return the stacked G, Fᵀ, Q of [steady, moving] for this time step.

        The predicted [P; xᵀ] is G [P; xᵀ] Fᵀ + Q: G = [[F, 0], [0, 1]], Q is (2, n + 1, n).
        """
        n = self._size
        # Stamps jitter: F is rebuilt unless dt repeats to 1e-9, Q unless to 1 %.
        if not abs(dt - self._transition_dt) <= 1e-9 * dt:
            self._build_transition(dt)
        g, f_t = self._g, self._f_t
        if effort_step != 0.0:
            # The effort steps at the start of the interval: ω̇ by RATE_GAIN times the step,
            # integrated into ω and θ over dt; in acceleration mode the DEA (so θ) steps with it
            # by DEA_GAIN.
            f = self._f.copy()
            f[:, THETA, RATE_GAIN] = 0.5 * dt * dt * effort_step
            f[:, OMEGA, RATE_GAIN] = dt * effort_step
            f[:, OMEGA_DOT, RATE_GAIN] = effort_step
            if n > DEA_GAIN:
                f[:, THETA, DEA_GAIN] = effort_step
            g = g.copy()
            g[:, :n, :n] = f
            f_t = f.transpose(0, 2, 1)
        return g, f_t, self._noise

    def _build_transition(self, dt):
        """Build self._f, self._g, self._f_t (without effort), self._noise and the step noise's."""
        tun = self._tuning
        n = self._size
        self._transition_dt = dt
        f = np.zeros((2, n, n))
        f[:, range(n), range(n)] = 1.0
        f[:, THETA, OMEGA] = f[:, OMEGA, OMEGA_DOT] = f[:, OMEGA_DOT, JERK] = dt
        f[:, THETA, OMEGA_DOT] = f[:, OMEGA, JERK] = 0.5 * dt * dt
        f[:, THETA, JERK] = dt ** 3 / 6.0
        f[:, THETA, DEA_RATE] = -dt
        decay = math.exp(-dt / tun.dea_rate_time)
        f[0, DEA_RATE, DEA_RATE] = 0.0
        f[1, DEA_RATE, DEA_RATE] = decay
        self._f = f
        self._f_t = f.transpose(0, 2, 1).copy()
        self._g = np.zeros((2, n + 1, n + 1))
        self._g[:, :n, :n] = f
        self._g[:, n, n] = 1.0
        if not abs(dt - self._noise_dt) <= 0.01 * dt:
            q = np.zeros((2, n + 1, n))
            q[:, :4, :4] = _chain_noise(dt, tun.snap_density)
            q[:, GYRO_BIAS, GYRO_BIAS] = tun.bias_walk * dt
            q[:, G_TILDE, G_TILDE] = tun.g_tilde_walk * dt
            q_c = tun.dea_rate_sd ** 2 * (1.0 - decay * decay)
            q[1, DEA_RATE, DEA_RATE] = q_c
            q[1, THETA, THETA] += q_c * dt * dt / 3.0
            q[1, THETA, DEA_RATE] = q[1, DEA_RATE, THETA] = -0.5 * q_c * dt
            gains = ((RATE_GAIN, tun.effort_gain_walk), (DEA_GAIN, tun.dea_gain_walk))
            for state, walk in gains[:n - G_TILDE - 1]:
                q[:, state, state] = walk * dt
            # an ω̇ step at the start of the interval, integrated into ω and θ (see _filter),
            # and the memory of the step statistic (see _match_step_noise)
            step = np.array((0.5 * dt * dt, dt, 1.0, 0.0))
            self._step_shape = np.multiply.outer(step, step)
            self._step_keep = math.exp(-dt / tun.step_noise_time)
            self._noise, self._noise_dt = q, dt

    def _filter(self, dt, gyro, effort_step, omega_dot, sine, cosine, var_omega_dot, var_sine,
                var_cosine):
        """
        One IMM cycle: mix, predict, update both models, detect jumps, reweight.

        Returns False if an innovation covariance is not positive definite: the filter has
        failed and restarts.
        """
        tun = self._tuning
        work = self._work
        x, p = work.x, work.p
        mu_steady, mu_moving = self._mu
        to_moving = 1.0 - math.exp(-tun.to_moving_rate * dt)
        to_steady = 1.0 - math.exp(-tun.to_steady_rate * dt)
        stay, leave = (1.0 - to_moving) * mu_steady, to_steady * mu_moving
        enter, keep = to_moving * mu_steady, (1.0 - to_steady) * mu_moving
        prior = (stay + leave, enter + keep)
        # w[j, i]: weight of model i in the mixed start of model j; w[j, 2] that of the spread
        # of the means (the mixed covariance: mean of the covariances plus that spread)
        w00, w01, w10, w11 = stay / prior[0], leave / prior[0], enter / prior[1], keep / prior[1]
        work.weights_flat[:] = (w00, w01, w00 * w01, w10, w11, w10 * w11)
        np.subtract(work.x_steady, work.x_moving, out=work.dx)
        np.multiply(work.dx_column, work.dx, out=work.spread)
        np.matmul(work.weights, work.terms_flat, out=work.mixed_flat)
        g, f_t, q = self._transition(dt, effort_step)
        # [P; xᵀ] predicted: [F P Fᵀ + Q; xᵀ Fᵀ]
        np.matmul(g, work.mixed, out=work.left)
        np.matmul(work.left, f_t, out=work.models)
        work.models += q
        if effort_step != 0.0 and tun.effort_gain_spread > 0.0:
            # The gains are not constants of the plant (in acceleration mode they change with β
            # and φ, and the DEA is atan of a force-linear a_h): a step's effect is uncertain in
            # proportion to its size.
            pairs = ((RATE_GAIN, OMEGA_DOT), (DEA_GAIN, THETA))
            for state, target in pairs[:self._size - RATE_GAIN]:
                spread = tun.effort_gain_spread * effort_step * x[:, state]
                p[:, target, target] += spread * spread
        untold = self._effort is None
        step_noise = self._step_noise
        if untold and step_noise > 0.0:
            # ω̇ steps the model does not know of (an effort it is not told): white, each
            # integrated over the interval into ω and θ
            p[:, :4, :4] += step_noise * self._step_shape
        rows = (gyro is not None, True, True, True)
        z = (gyro[0] if gyro is not None else 0.0, omega_dot, sine, cosine)
        variances = (gyro[1] if gyro is not None else _ABSENT_VARIANCE, var_omega_dot, var_sine,
                     var_cosine)
        joint = self._solve(x, p, rows, z, variances)
        if joint is None:
            return False
        hp, ph, solved, misfit, sine_nis, curvature = joint
        outlier = min(sine_nis) > (tun.jump_nis_continue if self._in_jump else tun.jump_nis)
        self._jumps = self._jumps + 1 if outlier else 0
        if self._jumps >= 2:
            self._jump_until = self._t + tun.jump_hold
        jump = self._in_jump = outlier or self._t <= self._jump_until
        if untold:
            self._match_step_noise(omega_dot, var_omega_dot)
        if not jump:
            self._released = False
            if curvature * curvature <= var_cosine:
                self._correct(x, p, hp, ph, solved, False)
            elif not (self._update(x, p, rows[:2] + (False, False), z, variances, False)
                      and self._update(x, p, (False, False, True, True), z, variances, False)):
                # l ω² far from linear over the ω innovation: the ζ2 rows follow the rates'
                return False
        elif not self._jump_update(x, p, dt, rows, z, variances):
            return False
        self._samples += 1
        if jump or self._samples % _SYMMETRIZE_EVERY == 0:
            p[...] = 0.5 * (p + p.transpose(0, 2, 1))
        if jump:
            self._mu = _AFTER_JUMP
            return True
        # misfit = νᵀ S⁻¹ ν + log det S = -2 log-likelihood of the sample
        steady, moving = -0.5 * misfit[0], -0.5 * misfit[1]
        top = max(steady, moving)
        steady = max(prior[0] * math.exp(steady - top), tun.probability_floor)
        moving = max(prior[1] * math.exp(moving - top), tun.probability_floor)
        self._mu = (steady / (steady + moving), moving / (steady + moving))
        return True

    def _match_step_noise(self, omega_dot, variance):
        """
        Set the variance of the ω̇ steps the model is not told of from −ζ1z/d's second differences.

        −ζ1z/d measures ω̇ whatever the base and the filter do (the base acceleration cancels in
        ζ1). Its second difference is 6 times its noise variance on a smooth motion; a white
        step δ of ω̇ adds 2 var δ, as in a closed loop whose effort the filter is not told. Half
        the excess of their running mean over `step_noise_ratio` times the noise's is var δ.
        """
        history = self._omega_dots
        self._omega_dots = (history[-1], omega_dot) if history else (omega_dot,)
        if len(history) < 2:
            return
        second = omega_dot - 2.0 * history[1] + history[0]
        noise = 6.0 * variance
        keep = self._step_keep
        mean_second2, mean_noise = self._step_fit
        clipped = min(second * second, _STEP_CLIP * noise)
        mean_second2 = keep * mean_second2 + (1.0 - keep) * clipped
        mean_noise = keep * mean_noise + (1.0 - keep) * noise
        self._step_fit = (mean_second2, mean_noise)
        excess = mean_second2 - self._tuning.step_noise_ratio * mean_noise
        self._step_noise = max(0.0, 0.5 * excess)

    def _jump_update(self, x, p, dt, rows, z, variances):
        """
        Update both predicted models at a jump, in place, staged (jumps are rare).

        The rates' rows first, then θ and g̃ afresh from the readings, then the ζ2 rows with
        the rate states as consider states. False if an S is not positive definite.
        """
        tun = self._tuning
        _, omega_dot, sine, cosine = z
        var_omega_dot = variances[1]
        nu2 = (omega_dot - x[:, OMEGA_DOT]) ** 2 / (p[:, OMEGA_DOT, OMEGA_DOT] + var_omega_dot)
        self._released = self._released or min(nu2.tolist()) > tun.jump_release_nis
        if self._released:
            # ω̇ off its model too (once in a run of jumps): the body moves with the DEA,
            # release ω̇ and j from their model so that ω̇ follows −ζ1z/d. A body that
            # keeps its motion through the jump keeps its ω̇ (θ is then measured precisely).
            p[:, OMEGA_DOT, OMEGA_DOT] += tun.jump_release * var_omega_dot
            p[:, JERK, JERK] += tun.jump_release * var_omega_dot / (dt * dt)
        if not self._update(x, p, rows[:2] + (False, False), z, variances, False):
            return False
        s_term = sine + self._distance * x[:, OMEGA_DOT]
        c_term = cosine + self._distance * x[:, OMEGA] ** 2
        x[:, THETA] = np.arctan2(s_term, c_term)
        x[:, G_TILDE] = np.hypot(s_term, c_term)
        p[:, (THETA, G_TILDE), :] = 0.0
        p[:, :, (THETA, G_TILDE)] = 0.0
        p[:, THETA, THETA] = tun.jump_theta_sd ** 2
        p[:, G_TILDE, G_TILDE] = tun.jump_g_tilde_sd ** 2
        return self._update(x, p, (False, False, True, True), z, variances, True)

    def _combine(self):
        """
        Return θ, ω, ω̇, g̃, their variances, b_g, var b_g, gains, their variances (mix).

        The last element tells whether both models are sound: finite variances and g̃ > 0.
        """
        mu0, mu1 = self._mu
        x0, x1 = self._work.x.tolist()
        p0, p1 = self._work.p.diagonal(0, 1, 2).tolist()
        # each variance: the mean of the models' plus the spread of their means
        spread = mu0 * mu1
        d_theta, d_omega, d_g, d_bias = (x0[i] - x1[i] for i in (THETA, OMEGA, G_TILDE, GYRO_BIAS))
        gains = tuple(mu0 * x0[i] + mu1 * x1[i] for i in range(RATE_GAIN, self._size))
        variances = tuple(mu0 * p0[i] + mu1 * p1[i] for i in range(RATE_GAIN, self._size))
        return (mu0 * x0[THETA] + mu1 * x1[THETA], mu0 * x0[OMEGA] + mu1 * x1[OMEGA],
                mu0 * x0[OMEGA_DOT] + mu1 * x1[OMEGA_DOT], mu0 * x0[G_TILDE] + mu1 * x1[G_TILDE],
                mu0 * p0[THETA] + mu1 * p1[THETA] + spread * d_theta * d_theta,
                mu0 * p0[OMEGA] + mu1 * p1[OMEGA] + spread * d_omega * d_omega,
                mu0 * p0[G_TILDE] + mu1 * p1[G_TILDE] + spread * d_g * d_g,
                mu0 * x0[GYRO_BIAS] + mu1 * x1[GYRO_BIAS],
                mu0 * p0[GYRO_BIAS] + mu1 * p1[GYRO_BIAS] + spread * d_bias * d_bias,
                gains + self._gains[len(gains):],
                variances + self._gain_variances[len(variances):],
                math.isfinite(sum(p0) + sum(p1)) and min(x0[G_TILDE], x1[G_TILDE]) > 0.0)

    def _solve(self, x, p, rows, z, variances):
        """
        Linearize the rows ω_g, −ζ1z/d, −ζ2x, ζ2z at x; return H P, P Hᵀ, S⁻¹ | S⁻¹ν, misfit, NIS.

        rows: which of the four are present (an absent row has h = 0, ν = 0 and unit variance,
        so it adds nothing); z: the readings, variances: their noise. Returns H P (2, 4, n), its
        transpose P Hᵀ (P is symmetric), [S⁻¹ | S⁻¹ν] (2, 4, 5), νᵀ S⁻¹ ν + log det S and the
        normalized −ζ2x innovation given the rates' rows (pairs of floats), and l ν_ω² (see
        _filter); or None if an S is not positive definite.
        """
        lever = self._distance
        rate, omega_dot, sine, cosine = z
        every_row = rows == _EVERY_ROW
        on_sine = 1.0 if rows[2] else 0.0
        on_cosine = 1.0 if rows[3] else 0.0
        entries, nus = [], []
        for state in x.tolist():
            theta, omega, alpha, _, bias, _, g_tilde = state[:7]
            sin_t, cos_t = math.sin(theta), math.cos(theta)
            entries += (on_sine * g_tilde * cos_t, -on_sine * lever, on_sine * sin_t,
                        -on_cosine * g_tilde * sin_t, -2.0 * on_cosine * lever * omega,
                        on_cosine * cos_t)
            nu = [rate - omega - bias, omega_dot - alpha, sine - g_tilde * sin_t + lever * alpha,
                  cosine - g_tilde * cos_t + lever * omega * omega]
            nus.append(nu if every_row else
                       [value if present else 0.0 for value, present in zip(nu, rows)])
        # the constant entries of H are those of its template; the others are all set here
        h = self._row_templates[rows[:2]]
        work = self._work
        h.put(work.zeta2_entries, entries)
        hp, ph = work.hp, work.ph
        np.matmul(h, p, out=hp)
        r0, r1, r2, r3 = variances if every_row else (
            value if present else _ABSENT_VARIANCE for value, present in zip(variances, rows))
        solved, misfit, sine_nis = [], [], []
        # l ν_ω²: the second-order term of ζ2z over the ω innovation, largest of both models
        curvature = lever * max(nus[0][0] ** 2, nus[1][0] ** 2)
        s_models = np.matmul(h, ph, out=work.innovation_covariance).tolist()
        for s, (n0, n1, n2, n3) in zip(s_models, nus):
            # S in 2x2 blocks: A of the rates' rows, B their coupling to the ζ2 rows, D
            (s00, s01, s02, s03), (_, s11, s12, s13), (_, _, s22, s23), (_, _, _, s33) = s
            s00, s11, s22, s33 = s00 + r0, s11 + r1, s22 + r2, s33 + r3
            det_a = s00 * s11 - s01 * s01
            if not (s00 > 0.0 and det_a > 0.0):
                return None
            # G = A⁻¹ B; C = D − Bᵀ G, the covariance of the ζ2 innovations given the rates'
            g00, g01 = (s11 * s02 - s01 * s12) / det_a, (s11 * s03 - s01 * s13) / det_a
            g10, g11 = (s00 * s12 - s01 * s02) / det_a, (s00 * s13 - s01 * s03) / det_a
            c00 = s22 - s02 * g00 - s12 * g10
            c01 = s23 - s02 * g01 - s12 * g11
            c11 = s33 - s03 * g01 - s13 * g11
            det_c = c00 * c11 - c01 * c01
            if not (c00 > 0.0 and det_c > 0.0):
                return None
            i00, i01, i11 = c11 / det_c, -c01 / det_c, c00 / det_c
            # the ζ2 innovations given the rates', and S⁻¹ν
            m2, m3 = n2 - g00 * n0 - g10 * n1, n3 - g01 * n0 - g11 * n1
            y2, y3 = i00 * m2 + i01 * m3, i01 * m2 + i11 * m3
            y0 = (s11 * n0 - s01 * n1) / det_a - g00 * y2 - g01 * y3
            y1 = (s00 * n1 - s01 * n0) / det_a - g10 * y2 - g11 * y3
            # S⁻¹ = [[A⁻¹ + E Gᵀ, −E], [−Eᵀ, C⁻¹]] with E = G C⁻¹
            e00, e01 = g00 * i00 + g01 * i01, g00 * i01 + g01 * i11
            e10, e11 = g10 * i00 + g11 * i01, g10 * i01 + g11 * i11
            a00 = s11 / det_a + e00 * g00 + e01 * g01
            a01 = -s01 / det_a + e00 * g10 + e01 * g11
            a11 = s00 / det_a + e10 * g10 + e11 * g11
            solved += (a00, a01, -e00, -e01, y0, a01, a11, -e10, -e11, y1,
                       -e00, -e10, i00, i01, y2, -e01, -e11, i01, i11, y3)
            misfit.append(n0 * y0 + n1 * y1 + n2 * y2 + n3 * y3 + math.log(det_a)
                          + math.log(det_c))
            sine_nis.append(m2 * m2 / c00)
        work.solved_flat[:] = solved
        return hp, ph, work.solved, misfit, sine_nis, curvature

    def _update(self, x, p, rows, z, variances, jump):
        """Apply these rows (see _solve) to both models in place; False if S is not definite."""
        joint = self._solve(x, p, rows, z, variances)
        if joint is not None:
            self._correct(x, p, *joint[:3], jump)
        return joint is not None

    def _correct(self, x, p, hp, ph, solved, jump):
        """
        Apply a joint update to both models in place: K = P Hᵀ S⁻¹, x += K ν, P -= K H P.

        hp = H P (2, m, n), ph = P Hᵀ, solved = [S⁻¹ | S⁻¹ν] (2, m, m + 1). Consider (Schmidt)
        states keep their means and the covariance entries among them: b_g in the moving model,
        every state but θ and g̃ at a jump (see _jump_masks).
        """
        if jump:
            gain = ph @ solved
            keep, mask = _JUMP_MASKS[ph.shape[1]]
            x += gain[:, :, -1] * keep
            p -= gain[:, :, :-1] @ hp * mask
            return
        work = self._work
        np.matmul(ph, solved, out=work.gain)
        # one consider entry: restored, cheaper than masking the whole update
        bias, bias_variance = x[1, GYRO_BIAS], p[1, GYRO_BIAS, GYRO_BIAS]
        x += work.step
        p -= np.matmul(work.kalman_gain, hp, out=work.reduction)
        x[1, GYRO_BIAS], p[1, GYRO_BIAS, GYRO_BIAS] = bias, bias_variance
