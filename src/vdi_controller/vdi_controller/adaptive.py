"""
Adaptive balance controllers of vdi-model.md sections 5 and 6 (pure numpy, no ROS).

Both controllers share one sampled-data scheme:

* ``update(t, estimate)`` computes the tracking error e, the filtered error r and the regressor Y
  from the estimate at t, advances the parameter estimate by one Euler step with the rate of this
  sample, theta_hat += Gamma Y^T r dt with dt = t - t_prev (the interval that ends at t), projects
  it onto the box [theta_hat_min, theta_hat_max], and returns the effort Y theta_hat + k r (torque
  mode) for the interval that starts at t. Using the newest rate rather than the previous one
  (explicit Euler) keeps the adaptation loop free of a one-sample delay: at 100 Hz it tracks the
  continuous-time solution more closely, and at 10 Hz the paper's Gamma = 1e3 stays stable where
  explicit Euler diverges. The first call after construction, ``reset()`` or a hold has no
  interval, so it does not adapt (dt = 0). The harness and the ROS node both call this class,
  so they integrate the same way.
* Projection: the Euler step is clipped into the box. For a box and a diagonal Gamma this is
  the projection of the adaptation law: a component on a bound stops moving outward and keeps
  moving inward, the others are untouched (zeroing the outward rate first would change
  nothing). With the true parameters inside the box the Lyapunov argument of the spec holds.
* Saturation: the effort is clipped to +-effort_limit; ``saturated`` is true exactly when the
  clip changed it. Anti-windup is the projection: adapting while saturated is what lets the law
  recover large angles, and a box keeps that adaptation bounded. Largest recoverable angle from
  rest with a 1000 N m limit (static limit asin(1000 / (m r_C g)) = 74 deg): 71 deg with a box
  of 3x Table I, 44 deg without a box, 38.5 deg either way with ``freeze_when_saturated``, which
  skips adaptation on saturated samples so that the inertia estimate that damps the return
  swing stays small. Without a box the freeze does limit the windup (+-2 m/s^2 square wave,
  1500 N m, 60 s: m r_C estimate 1.4e3 and 3 % of the samples saturated with it, 9.4e3 and 17 %
  without), so it is offered, off by default. With it, a sample whose adapted effort would be
  clipped keeps the previous theta_hat.
* Settled gains (off by default): with ``settled_alpha`` or ``settled_k`` set (0 keeps that
  gain), the law runs on the settled gains once the error has stayed within ``settle_band`` for
  ``settle_dwell``, and on alpha, k again at once when it leaves ``release_band`` (> settle_band;
  the hysteresis). It watches e through a complementary filter of time constant
  ``settle_filter``: e_f <- p + g (e - p), p = e_f + de/dt dt, g = max(dt / settle_filter,
  1 / n) for the n-th error since a restart (their mean until the memory is that long), with the
  law's own de/dt (the gyro's quiet rate), so e_f has no lag and the closed form's 0.735 deg of
  white noise a sample drops by sqrt(dt / (2 settle_filter)). While settled the law regulates
  e_f instead of e (the settled loop's slow pole then averages the filtered angle): with the
  closed form, tune's gains and settle_filter 1 s the steady RMS over 5-10 s drops from
  0.056 deg to 0.041 deg (1200 runs on six plants: 1.4 % -> 0.4 % of them above 0.1 deg; 2 s
  gives 0.036 deg, but a gyro scale error s leaves s times a transient's swing in e_f, which
  decays with settle_filter). With exact readings e_f = e, so the law and its proof are
  unchanged; while settled the output's ``error`` is e_f. Why: the steady variance of a fixed loop
  is at least sigma_theta^2 dt a / 2 for its slower pole a, and a fast settle needs a large a
  (vdi_analysis.tune); settled gains with a small alpha and a large k keep the fast pole and
  lower the slow one. Stability: V = 1/2 I_O r^2 + 1/2 e^2 + 1/2 Theta~' Gamma^-1 Theta~ does
  not contain k, and V-dot <= -(k - 1/2) r^2 - (alpha - 1/2) e^2 holds for either gain set
  (both > 1/2), so a switch of k leaves V continuous and non-increasing. alpha is in
  r = de/dt + alpha e: a switch makes r jump by (delta alpha) e and V by
  I_O (delta alpha) e (r + (delta alpha) e / 2), small because it happens with |e_f| within a
  band of a degree; the dwell and the hysteresis make the switches finite in any finite time,
  so V stays bounded and does not increase between them. A ramp of alpha would keep V
  continuous only with alpha-dot e in the regressor, an effort of I_O (delta alpha) e / ramp
  time; releasing needs the transient gains at once, so alpha steps. Costs: a rate bias b moves
  the settled equilibrium by about b / settled_alpha; with a quiet angle (the fused estimator)
  the gyro's noise dominates, and a small alpha passes more of it (measured: steady RMS
  0.013-0.018 deg -> 0.016-0.032 deg, no change without gyro noise). It pays on the closed
  form, whose angle noise dominates: the angle's share sigma_theta^2 dt alpha / 2 exceeds the
  rate's sigma_omega^2 dt / (2 alpha) for sigma_theta > sigma_omega / alpha (0.013 deg at
  100 Hz, alpha = 8). So the loop settles only while the estimate's own sd of the watched
  angle (theta_variance; beta_variance for the 'upright' target) is at least
  ``settle_min_sd``: the closed form reports 0.735 deg, the fused estimator about 0.02 deg,
  and one file of gains then serves both (0: always). The schedule
  restarts (transient gains, filter cleared) on ``reset()``, a hold, a fall and a time that
  goes backwards. The same scheme serves both modes (the acceleration 'upright' law has the
  same V; the 'dea' law has no proof either way).
* Fall: once the watched angle (theta in torque mode, beta in acceleration mode, where
  cos(beta) -> 0 makes the base force useless) exceeds max_inclination the controller latches
  STATUS_FALLEN with zero effort until ``reset()``.
* Unusable input (None, an INVALID estimate, or a non-finite field the law needs) returns a
  STATUS_HOLD output with zero effort, does not adapt, and restarts the time reference so that
  no Euler step spans the gap. A time that goes backwards restarts it as well.
"""

from dataclasses import dataclass
import math

import numpy as np

from vdi_common.actuation import ACTUATIONS
from vdi_controller.presets import PAPER
from vdi_estimator.estimate import STATUS_INVALID

# Values of vdi_msgs/ControllerState.
STATUS_ACTIVE = 0
STATUS_HOLD = 1
STATUS_STALE_INPUT = 2
STATUS_FALLEN = 3

# The defaults of each controller: the paper's law of its mode.
TORQUE, ACCELERATION = PAPER['torque'], PAPER['acceleration']
ACCELERATION_TARGETS = ('dea', 'upright')


@dataclass(frozen=True)
class ControlOutput:
    """The answer to one sample; the fields of vdi_msgs/ControllerState."""

    effort: float
    effort_unsaturated: float
    saturated: bool
    error: float
    filtered_error: float
    theta_hat: tuple
    status: int = STATUS_ACTIVE
    message: str = ''

    @property
    def fallen(self):
        """Return True when the controller has latched FALLEN."""
        return self.status == STATUS_FALLEN


def _positive_scalar(name, value, minimum, allow_inf=False, inclusive=False):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    below = value < minimum if inclusive else value <= minimum
    if math.isnan(value) or (math.isinf(value) and not allow_inf) or below:
        raise ValueError(f'{name} must be {">=" if inclusive else ">"} {minimum}'
                         f'{" or inf" if allow_inf else ""}, got {value}')
    return value


def _gain_or_off(name, value):
    """Return a settled gain: 0 (keep the transient gain) or > 1/2."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if not (value == 0.0 or (math.isfinite(value) and value > 0.5)):
        raise ValueError(f'{name} must be 0 (off) or > 0.5, got {value}')
    return value


def _parameter_vector(name, value, size, finite=True):
    try:
        array = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a list of {size} numbers, got {value!r}') from None
    if array.size != size:
        raise ValueError(f'{name} must have {size} elements, got {array.size}')
    if np.isnan(array).any() or (finite and not np.isfinite(array).all()):
        raise ValueError(f'{name} must be {"finite" if finite else "not NaN"}, got {value!r}')
    return array


class _AdaptiveController:
    """Common sampled-data machinery; subclasses supply the error, regressor and effort law."""

    size = 0

    def __init__(self, alpha, k, gamma, theta_hat_initial, theta_hat_min, theta_hat_max,
                 effort_limit, max_inclination, freeze_when_saturated, settled_alpha,
                 settled_k, settle_band, release_band, settle_dwell, settle_filter,
                 settle_min_sd):
        # alpha, k > 1/2 make V-dot negative definite (spec section 5).
        self.alpha = _positive_scalar('alpha', alpha, 0.5)
        self.k = _positive_scalar('k', k, 0.5)
        self.settled_alpha = _gain_or_off('settled_alpha', settled_alpha)
        self.settled_k = _gain_or_off('settled_k', settled_k)
        self.scheduled = bool(self.settled_alpha or self.settled_k)
        self.settle_band = _positive_scalar('settle_band', settle_band, 0.0)
        self.release_band = _positive_scalar('release_band', release_band, 0.0)
        if self.release_band <= self.settle_band:
            raise ValueError(f'release_band must be > settle_band, got {self.release_band} '
                             f'<= {self.settle_band}')
        self.settle_dwell = _positive_scalar('settle_dwell', settle_dwell, 0.0, inclusive=True)
        self.settle_filter = _positive_scalar('settle_filter', settle_filter, 0.0,
                                              inclusive=True)
        self.settle_min_sd = _positive_scalar('settle_min_sd', settle_min_sd, 0.0,
                                              inclusive=True)
        self.gamma = _parameter_vector('gamma', gamma, self.size)
        if (self.gamma < 0).any():
            raise ValueError(f'gamma must be >= 0, got {list(self.gamma)}')
        self.theta_hat_initial = _parameter_vector('theta_hat_initial', theta_hat_initial,
                                                   self.size)
        self.theta_hat_min = _parameter_vector('theta_hat_min', theta_hat_min, self.size,
                                               finite=False)
        self.theta_hat_max = _parameter_vector('theta_hat_max', theta_hat_max, self.size,
                                               finite=False)
        if (self.theta_hat_min > self.theta_hat_initial).any():
            raise ValueError('theta_hat_min must be <= theta_hat_initial element-wise, got '
                             f'{list(self.theta_hat_min)} > {list(self.theta_hat_initial)}')
        if (self.theta_hat_initial > self.theta_hat_max).any():
            raise ValueError('theta_hat_initial must be <= theta_hat_max element-wise, got '
                             f'{list(self.theta_hat_initial)} > {list(self.theta_hat_max)}')
        self.effort_limit = _positive_scalar('effort_limit', effort_limit, 0.0, allow_inf=True)
        self.max_inclination = _positive_scalar('max_inclination', max_inclination, 0.0)
        if self.max_inclination >= math.pi / 2:
            raise ValueError(f'max_inclination must be < pi/2, got {self.max_inclination}')
        self.freeze_when_saturated = bool(freeze_when_saturated)
        self.reset()

    def reset(self):
        """Restore theta_hat_initial, clear FALLEN and the time reference."""
        self._theta_hat = self.theta_hat_initial.copy()
        self._fallen = False
        self._restart()

    @property
    def theta_hat(self):
        """Return the current parameter estimate as a tuple."""
        return tuple(float(x) for x in self._theta_hat)

    @property
    def settled(self):
        """Return True while the law runs on the settled gains."""
        return self._settled

    def update(self, t, estimate):
        """Answer the estimate of sample time t (s) with the effort to hold from t on."""
        if estimate is None or getattr(estimate, 'status', 0) == STATUS_INVALID:
            return self._hold(math.nan, math.nan, 'no valid estimate')
        values = self._inputs(estimate)
        if not (math.isfinite(t) and all(math.isfinite(v) for v in values)):
            return self._hold(math.nan, math.nan, 'non-finite input')
        if self.scheduled:
            self._schedule(t, *self._error(*values), self._error_variance(estimate))
            if self._settled:   # the settled law regulates the filtered error
                values = self._with_error(values, self._error_filtered)
        error, filtered, regressor, angle = self._law(*values)
        if self._fallen or abs(angle) > self.max_inclination:
            self._fallen = True
            self._restart()
            return ControlOutput(0.0, 0.0, False, error, filtered, self.theta_hat,
                                 STATUS_FALLEN, 'inclination beyond max_inclination')
        candidate, message = self._adapted(t, regressor, filtered)
        unsaturated = self._effort(candidate, regressor, filtered, *values)
        if abs(unsaturated) > self.effort_limit and self.freeze_when_saturated:
            candidate = self._theta_hat
            unsaturated = self._effort(candidate, regressor, filtered, *values)
        self._theta_hat = candidate
        self._t_prev = t
        effort = min(max(unsaturated, -self.effort_limit), self.effort_limit)
        return ControlOutput(effort, unsaturated, effort != unsaturated, error, filtered,
                             self.theta_hat, STATUS_ACTIVE, message)

    def _adapted(self, t, regressor, filtered):
        """Return theta_hat after the projected Euler step that ends at t, and a message."""
        if self._t_prev is None:
            return self._theta_hat, ''
        dt = t - self._t_prev
        if dt < 0.0:
            return self._theta_hat, 'time went backwards: adaptation step skipped'
        step = self.gamma * regressor * filtered * dt
        return np.clip(self._theta_hat + step, self.theta_hat_min, self.theta_hat_max), ''

    def _schedule(self, t, error, error_rate, error_variance):
        """Filter the error, then choose the gains of this sample (module docstring)."""
        dt = math.nan if self._t_prev is None else t - self._t_prev
        if not dt >= 0.0:
            self._restart_schedule()
            self._error_filtered = error
        else:
            predicted = self._error_filtered + error_rate * dt
            # the mean of the errors so far until the filter's memory is that long
            self._filter_samples += 1
            gain = 1.0 if dt >= self.settle_filter else max(dt / self.settle_filter,
                                                            1.0 / self._filter_samples)
            self._error_filtered = predicted + gain * (error - predicted)
        size = abs(self._error_filtered)
        # A quiet estimate gains nothing from the settled set (module docstring): never settle.
        quiet = error_variance < self.settle_min_sd * self.settle_min_sd
        if quiet or size > self.release_band:
            self._settled = False
        if quiet or size >= self.settle_band:
            self._inside_since = None
        elif self._inside_since is None:
            self._inside_since = t
        if not self._settled and self._inside_since is not None and \
                t - self._inside_since >= self.settle_dwell:
            self._settled = True
        settled = self._settled
        self.active_alpha = self.settled_alpha if settled and self.settled_alpha else self.alpha
        self.active_k = self.settled_k if settled and self.settled_k else self.k

    def _restart(self):
        self._t_prev = None
        self._restart_schedule()

    def _restart_schedule(self):
        self._settled = False
        self._inside_since = None
        self._error_filtered = math.nan
        self._filter_samples = 1
        self.active_alpha, self.active_k = self.alpha, self.k

    def _hold(self, error, filtered, message):
        self._restart()
        status = STATUS_FALLEN if self._fallen else STATUS_HOLD
        return ControlOutput(0.0, 0.0, False, error, filtered, self.theta_hat, status, message)


class TorqueController(_AdaptiveController):
    """
    Torque at the base, regulating theta to the DEA (spec section 5, sign corrected).

    e = -theta, r = -theta_dot - alpha theta, Y = [theta_dot, -g~ sin theta, -alpha theta_dot],
    Theta = [K_d, m r_C, I_O], T = Y theta_hat + k r, theta_hat_dot = Gamma Y^T r.
    """

    size = 3

    def __init__(self, alpha=TORQUE['alpha'], k=TORQUE['k'], gamma=TORQUE['gamma'],
                 theta_hat_initial=TORQUE['theta_hat_initial'],
                 theta_hat_min=TORQUE['theta_hat_min'], theta_hat_max=TORQUE['theta_hat_max'],
                 effort_limit=TORQUE['effort_limit'],
                 max_inclination=TORQUE['max_inclination'], freeze_when_saturated=False,
                 settled_alpha=TORQUE['settled_alpha'], settled_k=TORQUE['settled_k'],
                 settle_band=TORQUE['settle_band'], release_band=TORQUE['release_band'],
                 settle_dwell=TORQUE['settle_dwell'], settle_filter=TORQUE['settle_filter'],
                 settle_min_sd=TORQUE['settle_min_sd']):
        super().__init__(alpha, k, gamma, theta_hat_initial, theta_hat_min, theta_hat_max,
                         effort_limit, max_inclination, freeze_when_saturated, settled_alpha,
                         settled_k, settle_band, release_band, settle_dwell, settle_filter,
                         settle_min_sd)

    @staticmethod
    def _inputs(estimate):
        return estimate.theta, estimate.theta_dot, estimate.g_tilde

    @staticmethod
    def _error(theta, theta_dot, g_tilde):
        return -theta, -theta_dot

    @staticmethod
    def _error_variance(estimate):
        return estimate.theta_variance

    @staticmethod
    def _with_error(values, error):
        """Return the inputs with the angle whose error is `error` in place of theta."""
        _, theta_dot, g_tilde = values
        return -error, theta_dot, g_tilde

    def _law(self, theta, theta_dot, g_tilde):
        alpha = self.active_alpha
        filtered = -theta_dot - alpha * theta
        regressor = np.array([theta_dot, -g_tilde * math.sin(theta), -alpha * theta_dot])
        return -theta, filtered, regressor, theta

    def _effort(self, theta_hat, regressor, filtered, *values):
        return float(regressor @ theta_hat) + self.active_k * filtered


class AccelerationController(_AdaptiveController):
    """
    Horizontal base force, the postural throttle (spec section 6).

    Target 'dea': e = -theta, r = -omega - alpha theta (the body leans onto the DEA and the base
    keeps accelerating); target 'upright': e = -beta, r = -omega - alpha beta.
    Y = [omega, -alpha omega, -g sin b, ((omega + r) cos b - alpha sin b) sin b omega],
    Theta = [K_d/r_C, I_C/r_C, m, m r_C], F_C = -(Y theta_hat + k r) / cos b with b = beta.
    """

    size = 4

    def __init__(self, acceleration_target='dea', alpha=ACCELERATION['alpha'],
                 k=ACCELERATION['k'], gamma=ACCELERATION['gamma'],
                 theta_hat_initial=ACCELERATION['theta_hat_initial'],
                 theta_hat_min=ACCELERATION['theta_hat_min'],
                 theta_hat_max=ACCELERATION['theta_hat_max'],
                 effort_limit=ACCELERATION['effort_limit'],
                 max_inclination=ACCELERATION['max_inclination'], gravity=9.81,
                 freeze_when_saturated=False, settled_alpha=ACCELERATION['settled_alpha'],
                 settled_k=ACCELERATION['settled_k'], settle_band=ACCELERATION['settle_band'],
                 release_band=ACCELERATION['release_band'],
                 settle_dwell=ACCELERATION['settle_dwell'],
                 settle_filter=ACCELERATION['settle_filter'],
                 settle_min_sd=ACCELERATION['settle_min_sd']):
        if acceleration_target not in ACCELERATION_TARGETS:
            raise ValueError(f'acceleration_target must be one of {ACCELERATION_TARGETS}, '
                             f'got {acceleration_target!r}')
        self.acceleration_target = acceleration_target
        self.gravity = _positive_scalar('gravity', gravity, 0.0)
        super().__init__(alpha, k, gamma, theta_hat_initial, theta_hat_min, theta_hat_max,
                         effort_limit, max_inclination, freeze_when_saturated, settled_alpha,
                         settled_k, settle_band, release_band, settle_dwell, settle_filter,
                         settle_min_sd)

    @staticmethod
    def _inputs(estimate):
        return estimate.theta, estimate.theta_dot, estimate.beta

    def _regulated(self, theta_value, beta_value):
        """Return the value of theta's kind for target 'dea', of beta's for 'upright'."""
        return theta_value if self.acceleration_target == 'dea' else beta_value

    def _error(self, theta, omega, beta):
        return -self._regulated(theta, beta), -omega

    def _error_variance(self, estimate):
        return self._regulated(estimate.theta_variance, estimate.beta_variance)

    def _with_error(self, values, error):
        """Return the inputs with the angle whose error is `error` as the regulated one."""
        theta, omega, beta = values
        return (-error, omega, beta) if self.acceleration_target == 'dea' else (
            theta, omega, -error)

    def _law(self, theta, omega, beta):
        alpha = self.active_alpha
        angle = self._regulated(theta, beta)
        filtered = -omega - alpha * angle
        s, c = math.sin(beta), math.cos(beta)
        regressor = np.array([omega, -alpha * omega, -self.gravity * s,
                              ((omega + filtered) * c - alpha * s) * s * omega])
        return -angle, filtered, regressor, beta

    def _effort(self, theta_hat, regressor, filtered, theta, omega, beta):
        return -(float(regressor @ theta_hat) + self.active_k * filtered) / math.cos(beta)


def make_controller(mode, acceleration_target='dea', **params):
    """
    Build the controller of mode 'torque' or 'acceleration' from ROS parameter names.

    Parameters whose value is None take the mode's default (the paper's law, presets.PAPER), so
    one set of node parameters serves both modes; acceleration_target is used by the
    acceleration mode only.
    """
    params = {name: value for name, value in params.items() if value is not None}
    if mode == 'torque':
        return TorqueController(**params)
    if mode == 'acceleration':
        return AccelerationController(acceleration_target=acceleration_target, **params)
    raise ValueError(f'mode must be one of {ACTUATIONS}, got {mode!r}')


def true_parameters(mode, plant):
    """
    Return the exact Theta of the mode for a plant (anything with PlantParams' fields).

    torque: [K_d, m r_C, I_O]; acceleration: [K_d / r_C, I_C / r_C, m, m r_C].
    """
    m, r_c, i_c, k_d = plant.mass, plant.com_distance, plant.inertia_com, plant.damping
    if mode == 'torque':
        return (k_d, m * r_c, i_c + m * r_c ** 2)
    if mode == 'acceleration':
        return (k_d / r_c, i_c / r_c, m, m * r_c)
    raise ValueError(f'mode must be one of {ACTUATIONS}, got {mode!r}')
