"""
N closed loops at once: the harness's plant, sensors, closed form and controllers on arrays.

Each run is a `harness.Scenario` and follows the harness's sampling convention and arithmetic
(the same RK4 stages, the closed form's operator-only terms, the controller's projected explicit
Euler step), so a run of the batch equals the scalar `run_closed_loop` of its scenario to
rounding (1e-9 is tested). Every run draws its sensor noise from its own
np.random.default_rng(seed), 9 normals a sample, as SensorSimulator does: blocks of samples are
drawn at once, which consumes the stream in the same order.

A batch shares mode, duration, rate_hz and substeps; plants, geometry, noise, seeds, initial
states, profiles, estimator and controller parameters are per run. Only the closed form is
vectorized (`estimator_mode` 'closed_form'). The acceleration law needs β, which the closed form
takes from an IMM filter with a varying number of branches (estimate.GravityAngleFilter): each
run keeps its own filter, updated per sample, so acceleration batches are exact but several
times slower. In torque mode β is not computed (the law does not use it): the estimate's 'beta'
and 'phi' are NaN there. A run stops, as in the harness, after the sample where the plant fell
or the controller latched FALLEN; its arrays are NaN from there on (`length` samples are valid).
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
import math
import types

import numpy as np

from vdi_analysis.harness import ClosedLoopResult
from vdi_analysis.harness import CONTROL_FIELDS
from vdi_analysis.harness import ESTIMATE_FIELDS
from vdi_analysis.harness import TRUTH_FIELDS
from vdi_controller.adaptive import make_controller
from vdi_controller.adaptive import STATUS_ACTIVE
from vdi_controller.adaptive import STATUS_FALLEN
from vdi_controller.adaptive import STATUS_HOLD
from vdi_estimator import make_estimator
# The closed form's arithmetic, written to give the same results on floats and arrays.
from vdi_estimator.closed_form import cosine_accelerometers
from vdi_estimator.closed_form import cosine_gyro
from vdi_estimator.closed_form import sine_terms
from vdi_estimator.estimate import out_of_plane
from vdi_estimator.estimate import STATUS_DEGRADED
from vdi_estimator.estimate import STATUS_INVALID
from vdi_estimator.estimate import STATUS_OK
from vdi_sim.sensors import specific_forces
from vdi_sim.sensors import white_noise_sigma

CHUNK = 2048  # runs per array pass: large enough to amortize numpy's per-call cost
NOISE_BLOCK = 128  # samples of noise drawn per run at once
SUMMARY_FIELDS = ('fell', 'settle_time', 'steady_rms', 'peak_effort', 'effort_min',
                  'effort_max')


@dataclass(frozen=True)
class BatchResult:
    """
    The runs of a batch; arrays have one row per run.

    summary: SUMMARY_FIELDS of ClosedLoopResult, shape (N,). length: valid samples per run.
    With traces: truth, estimate, control as dicts of (N, samples) arrays (NaN after a run's
    end) and theta_hat (N, samples, parameters); otherwise None.
    """

    scenarios: tuple
    t: np.ndarray
    length: np.ndarray
    summary: dict
    truth: dict = None
    estimate: dict = None
    control: dict = None
    theta_hat: np.ndarray = None

    def __len__(self):
        """Return the number of runs."""
        return len(self.scenarios)

    def __getattr__(self, name):
        """Return a summary field as an attribute (fell, settle_time, ...)."""
        if name in SUMMARY_FIELDS:
            return self.summary[name]
        raise AttributeError(name)

    def result(self, i):
        """Return run i as a ClosedLoopResult (needs traces)."""
        if self.truth is None:
            raise ValueError('the batch was run without traces')
        n = int(self.length[i])

        def rows(table):
            return {name: column[i, :n].copy() for name, column in table.items()}

        control = rows(self.control)
        control['saturated'] = control['saturated'].astype(bool)
        return ClosedLoopResult(
            scenario=self.scenarios[i], t=self.t[:n].copy(), truth=rows(self.truth),
            estimate=rows(self.estimate), control=control,
            theta_hat=self.theta_hat[i, :n].copy(),
            **{name: (bool if name == 'fell' else float)(self.summary[name][i])
               for name in SUMMARY_FIELDS})


def run_batch(scenarios, traces=True, workers=1, progress=None):
    """
    Run the scenarios; return a BatchResult in their order.

    workers > 1 runs chunks of runs in that many processes. progress: an object with
    update(runs) (a tqdm bar), told after each chunk.
    """
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ValueError('no scenarios')
    _check_shared(scenarios)
    size = CHUNK if workers <= 1 else max(1, min(CHUNK, math.ceil(len(scenarios) / workers)))
    chunks = [scenarios[i:i + size] for i in range(0, len(scenarios), size)]
    parts = []
    if workers <= 1 or len(chunks) == 1:
        for chunk in chunks:
            parts.append(_run_chunk(chunk, traces))
            if progress is not None:
                progress.update(len(chunk))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for chunk, part in zip(chunks, pool.map(_run_chunk, chunks, [traces] * len(chunks))):
                parts.append(part)
                if progress is not None:
                    progress.update(len(chunk))
    return _concatenate(scenarios, parts, traces)


def _check_shared(scenarios):
    first = scenarios[0]
    for name in ('mode', 'duration', 'rate_hz', 'substeps'):
        values = {getattr(s, name) for s in scenarios}
        if len(values) > 1:
            raise ValueError(f'a batch shares {name}, got {sorted(values)}')
    if first.substeps < 1 or first.rate_hz <= 0.0 or first.duration < 0.0:
        raise ValueError('need substeps >= 1, rate_hz > 0 and duration >= 0')
    modes = {s.estimator_mode for s in scenarios}
    if modes != {'closed_form'}:
        raise ValueError(f'the batch harness runs the closed form only, got {sorted(modes)}')
    if not all(s.estimator_told_effort for s in scenarios):
        raise ValueError('the batch harness tells every estimator the effort')


def _concatenate(scenarios, parts, traces):
    def join(key):
        return {name: np.concatenate([getattr(p, key)[name] for p in parts])
                for name in getattr(parts[0], key)}

    return BatchResult(
        scenarios=scenarios, t=parts[0].t, length=np.concatenate([p.length for p in parts]),
        summary=join('summary'),
        truth=join('truth') if traces else None, estimate=join('estimate') if traces else None,
        control=join('control') if traces else None,
        theta_hat=np.concatenate([p.theta_hat for p in parts]) if traces else None)


class _Plants:
    """The plants of the runs, RK4 on arrays (vdi_sim.plant.Plant's stages and fall rule)."""

    def __init__(self, scenarios):
        def column(name):
            return np.array([getattr(s.plant, name) for s in scenarios], dtype=float)

        self.torque = scenarios[0].mode == 'torque'
        self.gravity = column('gravity')
        self.mass = column('mass')
        self.com = column('com_distance')
        self.inertia_com = column('inertia_com')
        self.inertia_base = np.array([s.plant.inertia_base for s in scenarios])
        self.damping = column('damping')
        self.fall_angle = column('fall_angle')
        self.mass_com = self.mass * self.com
        self.mass_com_sq = self.mass_com * self.com
        # One evaluation per distinct profile and stage time (all runs share the clock).
        profiles = {}
        self.profile_index = np.array([profiles.setdefault(id(s.base_profile), len(profiles))
                                       for s in scenarios])
        self.profiles = [None] * len(profiles)
        for s in scenarios:
            self.profiles[profiles[id(s.base_profile)]] = s.base_profile
        self.beta = np.array([float(s.initial_beta) for s in scenarios])
        self.omega = np.array([float(s.initial_omega) for s in scenarios])
        if (np.abs(self.beta) >= self.fall_angle).any():
            raise ValueError('a run starts at or beyond its fall_angle')
        self.position = np.zeros(len(scenarios))
        self.velocity = np.zeros(len(scenarios))
        self.fallen = np.zeros(len(scenarios), dtype=bool)
        # The base moves when pushed (acceleration mode) or by a profile.
        self.moving_base = not (self.torque and self.profiles == [None])
        # The plant's clock, accumulated as Plant accumulates it.
        self.t = 0.0

    def base_acceleration(self, t):
        """Return (a_h, a_z) of every run at time t."""
        if self.profiles == [None]:
            return 0.0, 0.0
        values = np.array([(0.0, 0.0) if p is None else p(t) for p in self.profiles],
                          dtype=float)
        if not np.isfinite(values).all():
            raise ValueError(f'a profile returned a non-finite base acceleration at t={t!r}')
        return values[self.profile_index, 0], values[self.profile_index, 1]

    def accelerations(self, t, beta, omega, effort):
        """Return (omega_dot, a_h, a_z) of every run."""
        a_h, a_z = self.base_acceleration(t)
        sin_b = np.sin(beta)
        if self.torque:
            if not self.moving_base:
                # (g + 0) sin b - 0 cos b is g sin b exactly: no cosine needed.
                gravity_torque = self.mass_com * (self.gravity * sin_b)
            else:
                gravity_torque = self.mass_com * ((self.gravity + a_z) * sin_b
                                                  - a_h * np.cos(beta))
            omega_dot = (gravity_torque - self.damping * omega + effort) / self.inertia_base
            return omega_dot, a_h, a_z
        cos_b = np.cos(beta)
        if np.any(a_h != 0.0):
            raise ValueError('in acceleration mode a_h follows from the force; use a '
                             'heave-only profile')
        omega_sq = omega * omega
        inertia = self.inertia_com + self.mass_com_sq * sin_b * sin_b
        omega_dot = (-self.damping * omega
                     - self.mass_com_sq * sin_b * cos_b * omega_sq
                     + self.mass_com * (self.gravity + a_z) * sin_b
                     - self.com * cos_b * effort) / inertia
        a_h = effort / self.mass + self.com * (sin_b * omega_sq - cos_b * omega_dot)
        return omega_dot, a_h, a_z

    def truth(self, effort):
        """Return the truth fields of every run with this effort acting (Plant.truth)."""
        omega_dot, a_h, a_z = self.accelerations(self.t, self.beta, self.omega, effort)
        still = self.fallen
        omega_dot = np.where(still, 0.0, omega_dot)
        a_h = np.where(still, 0.0, a_h)
        a_z = np.where(still, 0.0, a_z)
        vertical = self.gravity + a_z
        phi = np.arctan2(a_h, vertical)
        return {'beta': self.beta, 'omega': self.omega, 'omega_dot': omega_dot,
                'theta': self.beta - phi, 'phi': phi, 'g_tilde': np.hypot(a_h, vertical),
                'base_position': self.position, 'base_velocity': self.velocity,
                'base_acceleration': a_h, 'base_vertical_acceleration': a_z,
                'effort': effort}

    def step(self, effort, dt, substeps, active):
        """Advance the active, standing runs by dt with the effort held."""
        t0 = self.t
        h = dt / substeps
        half = 0.5 * h
        sixth = h / 6.0
        acc = self.accelerations
        alive = active & ~self.fallen
        t = t0
        beta, omega = self.beta.copy(), self.omega.copy()
        x, v = self.position.copy(), self.velocity.copy()
        for i in range(substeps):
            wd1, ah1, _ = acc(t, beta, omega, effort)
            w2 = omega + half * wd1
            wd2, ah2, _ = acc(t + half, beta + half * omega, w2, effort)
            w3 = omega + half * wd2
            wd3, ah3, _ = acc(t + half, beta + half * w2, w3, effort)
            w4 = omega + h * wd3
            wd4, ah4, _ = acc(t + h, beta + h * w3, w4, effort)
            if self.moving_base:
                v2 = v + half * ah1
                v3 = v + half * ah2
                v4 = v + h * ah3
            new = (beta + sixth * (omega + 2.0 * (w2 + w3) + w4),
                   omega + sixth * (wd1 + 2.0 * (wd2 + wd3) + wd4))
            if self.moving_base:
                new += (x + sixth * (v + 2.0 * (v2 + v3) + v4),
                        v + sixth * (ah1 + 2.0 * (ah2 + ah3) + ah4))
            else:
                new += (x, v)  # a_h = 0 throughout: x + 0 and v + 0 exactly
            everyone = alive.all()
            beta, omega, x, v = new if everyone else (
                np.where(alive, a, b) for a, b in zip(new, (beta, omega, x, v)))
            t = t0 + (i + 1) * h
            total = beta + omega + x + v
            if not np.isfinite(total if everyone else np.where(alive, total, 0.0)).all():
                raise ValueError(f'integration made a state non-finite at t={t!r}')
            fell = alive & (np.abs(beta) >= self.fall_angle)
            if fell.any():
                omega = np.where(fell, 0.0, omega)
                v = np.where(fell, 0.0, v)
                self.fallen |= fell
                alive &= ~fell
        self.t = t0 + dt
        self.beta, self.omega, self.position, self.velocity = beta, omega, x, v


class _Sensors:
    """Noisy readings of every run, each from its own generator (SensorSimulator)."""

    def __init__(self, scenarios, samples):
        self.geometry = types.SimpleNamespace(
            sensor_distance=np.array([s.geometry.sensor_distance for s in scenarios]),
            sensor_baseline=np.array([s.geometry.sensor_baseline for s in scenarios]))
        self.gravity = np.array([s.plant.gravity for s in scenarios])
        self.accel_sigma = np.array([white_noise_sigma(s.accel_noise_density, s.rate_hz)
                                     for s in scenarios])
        self.gyro_sigma = np.array([white_noise_sigma(s.gyro_noise_density, s.rate_hz)
                                    for s in scenarios])
        self.gyro_bias = np.array([float(s.gyro_bias) for s in scenarios])
        self.sigmas = np.repeat(np.stack((self.accel_sigma, self.gyro_sigma), axis=1),
                                (6, 3), axis=1)
        self.generators = [np.random.default_rng(s.seed) for s in scenarios]
        self.samples = samples
        self.block = None

    def noise(self, k):
        """Return the (N, 9) noise of sample k (sigma times the run's next 9 normals)."""
        j = k % NOISE_BLOCK
        if j == 0:
            count = min(NOISE_BLOCK, self.samples - k)
            self.block = np.empty((len(self.generators), count, 9))
            for generator, rows in zip(self.generators, self.block):
                generator.standard_normal(out=rows)
        return self.sigmas * self.block[:, j]

    def sample(self, k, truth):
        """Return (front, rear, gyro pitch rate) of every run."""
        front, rear = specific_forces(self.geometry, self.gravity, truth['beta'],
                                      truth['omega'], truth['omega_dot'],
                                      truth['base_acceleration'],
                                      truth['base_vertical_acceleration'])
        noise = self.noise(k)
        return (front + noise[:, 0:3], rear + noise[:, 3:6],
                truth['omega'] + self.gyro_bias + noise[:, 7])


class _ClosedForms:
    """The closed form of every run on arrays; β (acceleration mode) from each run's filter."""

    def __init__(self, scenarios, accel_variance, gyro_variance, with_beta):
        # Each run's estimator as the harness builds it: it validates the arguments, holds the
        # settings read below, and its GravityAngleFilter gives β.
        self.scalars = [make_estimator('closed_form', **{
            'geometry': s.geometry, 'gravity': s.plant.gravity, 'actuation': s.mode,
            **s.estimator}) for s in scenarios]
        self.distance = np.array([e._distance for e in self.scalars])
        self.baseline = np.array([e._baseline for e in self.scalars])
        self.lever = self.distance / self.baseline
        self.gyro_centripetal = np.array([e._gyro_centripetal for e in self.scalars])
        self.min_g_tilde = np.array([e._min_g_tilde for e in self.scalars])
        self.gyro_bias = np.array([e.gyro_bias for e in self.scalars])
        self.front_bias = np.array([e.accel_bias[0] for e in self.scalars])
        self.rear_bias = np.array([e.accel_bias[1] for e in self.scalars])
        self.accel_variance = np.where(accel_variance >= 0.0, accel_variance, math.nan)
        self.gyro_variance = np.where(gyro_variance >= 0.0, gyro_variance, math.nan)
        self.with_beta = with_beta

    def update(self, t, front, rear, gyro_rate, active, effort):
        """
        Return the estimate fields of every run (ClosedFormEstimator.update on arrays).

        effort: the effort held before the sample, which β is told in acceleration mode.
        """
        front = front - self.front_bias
        rear = rear - self.rear_bias
        fxf, fyf, fzf = front.T
        fxr, fyr, fzr = rear.T
        v = self.accel_variance
        omega = gyro_rate - self.gyro_bias
        var_omega = self.gyro_variance
        lever = self.lever
        omega_dot, var_omega_dot, s, var_s, cov_s_omega_dot, cov_c_omega_dot = sine_terms(
            lever, self.baseline, fxf, fzf, fxr, fzr, v, v, v, v)
        cosine = cosine_accelerometers(lever, fxf, fzf, fxr, fzr, v, v, v, v)
        if self.gyro_centripetal.any():
            cosine = [np.where(self.gyro_centripetal, g, a) for g, a in zip(
                cosine_gyro(lever, self.distance, fzf, fzr, v, v, omega, var_omega), cosine)]
        c, var_c, cov = cosine
        g2 = s * s + c * c
        g_tilde = np.sqrt(g2)
        free_fall = g_tilde < self.min_g_tilde
        theta = np.arctan2(s, c)
        oop = out_of_plane(fyf, v) | out_of_plane(fyr, v)
        status = np.where(oop, STATUS_DEGRADED, STATUS_OK)
        if free_fall.any():
            theta = np.where(free_fall, math.nan, theta)
            status = np.where(free_fall, STATUS_INVALID, status)
        beta = np.full(theta.shape, math.nan)
        beta_variance = np.full(theta.shape, math.nan)
        if self.with_beta:
            for i in np.flatnonzero(active):
                measured = ((s[i], c[i], var_s[i], var_c[i], cov[i]) if not free_fall[i]
                            else (math.nan,) * 5)
                scalar = self.scalars[i]
                beta[i], beta_variance[i] = scalar._gravity_angle.update(
                    t, *(float(x) for x in measured), float(omega[i]), float(var_omega[i]),
                    float(effort[i]) if scalar._force_actuated else None, float(omega_dot[i]),
                    float(var_omega_dot[i]), float(cov_s_omega_dot[i]),
                    float(cov_c_omega_dot[i]))
        # The closed form's var θ (ClosedFormEstimator), which the settled gain set looks at.
        theta_variance = (c * c * var_s - 2.0 * s * c * cov + s * s * var_c) / (g2 * g2)
        return {'status': status, 'theta': theta, 'theta_dot': omega, 'theta_ddot': omega_dot,
                'g_tilde': g_tilde, 'phi': beta - theta, 'beta': beta,
                'theta_variance': theta_variance, 'beta_variance': beta_variance}


class _Controllers:
    """
    The adaptive law of every run on arrays (adaptive._AdaptiveController.update).

    Parameter vectors are stored one row per element, (P, N), so that the regressor's columns
    combine with them without stacking.
    """

    def __init__(self, scenarios):
        laws = [make_controller(s.mode, **s.controller) for s in scenarios]
        self.torque = scenarios[0].mode == 'torque'

        def rows(name):
            return np.array([getattr(law, name) for law in laws]).T.copy()

        self.alpha = np.array([law.alpha for law in laws])
        self.k = np.array([law.k for law in laws])
        self.gamma = rows('gamma')
        self.theta_hat = rows('theta_hat_initial')
        self.theta_hat_min = rows('theta_hat_min')
        self.theta_hat_max = rows('theta_hat_max')
        self.effort_limit = np.array([law.effort_limit for law in laws])
        self.max_inclination = np.array([law.max_inclination for law in laws])
        self.freeze = np.array([law.freeze_when_saturated for law in laws])
        if not self.torque:
            self.upright = np.array([law.acceleration_target == 'upright' for law in laws])
            self.gravity = np.array([law.gravity for law in laws])
        self.fallen = np.zeros(len(laws), dtype=bool)
        self.t_prev = np.full(len(laws), math.nan)
        # The settled gain set (adaptive module docstring).
        for name in ('settled_alpha', 'settled_k', 'settle_band', 'release_band',
                     'settle_dwell', 'settle_filter', 'settle_min_sd'):
            setattr(self, name, np.array([getattr(law, name) for law in laws]))
        self.scheduled = np.array([law.scheduled for law in laws])
        self.error_filtered = np.full(len(laws), math.nan)
        self.filter_samples = np.ones(len(laws))
        self.inside_since = np.full(len(laws), math.nan)
        self.settled = np.zeros(len(laws), dtype=bool)

    def _schedule(self, t, error, error_rate, error_variance):
        """Return the (alpha, k) of every run after its schedule's step at t."""
        dt = t - self.t_prev
        restart = ~(dt >= 0.0)
        predicted = self.error_filtered + error_rate * dt
        self.filter_samples = np.where(restart, 1.0, self.filter_samples + 1.0)
        gain = np.where(dt >= self.settle_filter, 1.0,
                        np.maximum(dt / self.settle_filter, 1.0 / self.filter_samples))
        self.error_filtered = np.where(restart, error, predicted + gain * (error - predicted))
        self.settled &= ~restart
        self.inside_since = np.where(restart, math.nan, self.inside_since)
        size = np.abs(self.error_filtered)
        quiet = error_variance < self.settle_min_sd * self.settle_min_sd
        self.settled &= ~(quiet | (size > self.release_band))
        self.inside_since = np.where(quiet | (size >= self.settle_band), math.nan, np.where(
            np.isnan(self.inside_since), t, self.inside_since))
        self.settled |= t - self.inside_since >= self.settle_dwell
        alpha = np.where(self.settled & (self.settled_alpha != 0.0), self.settled_alpha,
                         self.alpha)
        k = np.where(self.settled & (self.settled_k != 0.0), self.settled_k, self.k)
        return alpha, k

    def _law(self, t, estimate):
        """Return (inputs, error, filtered, regressor columns, watched angle, cos beta, k)."""
        theta, rate = estimate['theta'], estimate['theta_dot']
        angle = theta if self.torque else np.where(self.upright, estimate['beta'], theta)
        alpha, k = self.alpha, self.k
        if self.scheduled.any():
            variance = estimate['theta_variance'] if self.torque else np.where(
                self.upright, estimate['beta_variance'], estimate['theta_variance'])
            alpha, k = self._schedule(t, -angle, -rate, variance)
            # the settled law regulates the filtered error
            settled = self.settled & self.scheduled
            angle = np.where(settled, -self.error_filtered, angle)
            if self.torque:
                theta = angle
            else:
                theta = np.where(self.upright, theta, angle)
                estimate = {**estimate, 'beta': np.where(self.upright, angle, estimate['beta'])}
        if self.torque:
            inputs = (theta, rate, estimate['g_tilde'])
            filtered = -rate - alpha * theta
            regressor = (rate, -estimate['g_tilde'] * np.sin(theta), -alpha * rate)
            return inputs, -theta, filtered, regressor, theta, None, k
        beta = estimate['beta']
        inputs = (theta, rate, beta)
        filtered = -rate - alpha * angle
        s, c = np.sin(beta), np.cos(beta)
        regressor = (rate, -alpha * rate, -self.gravity * s,
                     ((rate + filtered) * c - alpha * s) * s * rate)
        return inputs, -angle, filtered, regressor, beta, c, k

    @staticmethod
    def _effort(theta_hat, regressor, filtered, cos_beta, k):
        law = regressor[0] * theta_hat[0]
        for column, parameter in zip(regressor[1:], theta_hat[1:]):
            law = law + column * parameter
        law = law + k * filtered
        return law if cos_beta is None else -law / cos_beta

    def update(self, t, estimate):
        """Return the CONTROL_FIELDS and theta_hat (P, N) of every run's answer at time t."""
        inputs, error, filtered, regressor, angle, cos_beta, k = self._law(t, estimate)
        usable = (estimate['status'] != STATUS_INVALID) & np.isfinite(sum(inputs))
        nan = math.nan
        all_usable = usable.all()
        if not all_usable:
            error = np.where(usable, error, nan)
            filtered = np.where(usable, filtered, nan)
        self.fallen |= usable & (np.abs(angle) > self.max_inclination)
        acting = usable & ~self.fallen
        everyone = acting.all()
        dt = t - self.t_prev
        adapts = acting & (dt >= 0.0)
        step = [g * y * filtered * dt for g, y in zip(self.gamma, regressor)]
        candidate = np.clip(self.theta_hat + step, self.theta_hat_min, self.theta_hat_max)
        if not adapts.all():
            candidate = np.where(adapts, candidate, self.theta_hat)
        unsaturated = self._effort(candidate, regressor, filtered, cos_beta, k)
        frozen = acting & self.freeze & (np.abs(unsaturated) > self.effort_limit)
        if frozen.any():
            candidate = np.where(frozen, self.theta_hat, candidate)
            unsaturated = np.where(frozen, self._effort(candidate, regressor, filtered,
                                                        cos_beta, k), unsaturated)
        # Holds and the fall restart the time reference; an answer keeps t for the next step.
        if everyone:
            self.theta_hat = candidate
            self.t_prev = np.full(dt.shape, t)
        else:
            self.theta_hat = np.where(acting, candidate, self.theta_hat)
            self.t_prev = np.where(acting, t, nan)
            unsaturated = np.where(acting, unsaturated, 0.0)
        effort = np.clip(unsaturated, -self.effort_limit, self.effort_limit)
        status = np.where(self.fallen, STATUS_FALLEN,
                          np.where(acting, STATUS_ACTIVE, STATUS_HOLD))
        return {'effort': effort, 'effort_unsaturated': unsaturated,
                'saturated': (effort != unsaturated).astype(float), 'error': error,
                'filtered_error': filtered, 'status': status.astype(float)}, self.theta_hat


def _run_chunk(scenarios, traces):
    """Run scenarios sharing mode, duration, rate and substeps; return a BatchResult."""
    first = scenarios[0]
    n = len(scenarios)
    dt = 1.0 / first.rate_hz
    samples = int(round(first.duration * first.rate_hz)) + 1
    plants = _Plants(scenarios)
    sensors = _Sensors(scenarios, samples)
    estimators = _ClosedForms(scenarios, sensors.accel_sigma ** 2, sensors.gyro_sigma ** 2,
                              with_beta=first.mode == 'acceleration')
    controllers = _Controllers(scenarios)
    tracker = _Summary(scenarios, samples, dt)
    recorded = None
    if traces:
        recorded = {'truth': {name: np.full((n, samples), math.nan) for name in TRUTH_FIELDS},
                    'estimate': {name: np.full((n, samples), math.nan)
                                 for name in ESTIMATE_FIELDS},
                    'control': {name: np.full((n, samples), math.nan)
                                for name in CONTROL_FIELDS},
                    'theta_hat': np.full((n, samples, controllers.theta_hat.shape[0]),
                                         math.nan)}
    effort = np.zeros(n)
    active = np.ones(n, dtype=bool)
    length = np.zeros(n, dtype=int)
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        for k in range(samples):
            t = k * dt
            truth = plants.truth(effort)
            front, rear, gyro_rate = sensors.sample(k, truth)
            estimate = estimators.update(t, front, rear, gyro_rate, active, effort)
            control, theta_hat = controllers.update(t, estimate)
            if traces:
                rows = np.flatnonzero(active)
                for key, values in (('truth', truth), ('estimate', estimate),
                                    ('control', control)):
                    for name, column in recorded[key].items():
                        column[rows, k] = np.broadcast_to(values[name], (n,))[rows]
                recorded['theta_hat'][rows, k] = theta_hat.T[rows]
            tracker.record(k, truth, control['effort'], active)
            length[active] = k + 1
            stopping = active & (plants.fallen | (control['status'] == STATUS_FALLEN))
            tracker.fell |= stopping
            active &= ~stopping
            if not active.any():
                break
            effort = np.where(active, control['effort'], 0.0)
            plants.step(effort, dt, first.substeps, active)
    summary = tracker.finish()
    t = np.arange(samples) * dt
    if traces:
        return BatchResult(scenarios, t, length, summary, **recorded)
    return BatchResult(scenarios, t, length, summary)


class _Summary:
    """Settle time, steady RMS and effort extremes of every run, accumulated per sample."""

    def __init__(self, scenarios, samples, dt):
        n = len(scenarios)
        self.dt = dt
        self.upright = np.array([s.regulated == 'beta' for s in scenarios])
        self.band = np.array([s.settle_band for s in scenarios])
        self.steady_after = np.array([0.5 * s.duration if s.steady_after is None
                                      else s.steady_after for s in scenarios])
        self.last_outside = np.full(n, -1)
        self.outside = np.zeros(n, dtype=bool)
        self.square_sum = np.zeros(n)
        self.count = np.zeros(n)
        self.effort_min = np.full(n, math.inf)
        self.effort_max = np.full(n, -math.inf)
        self.fell = np.zeros(n, dtype=bool)

    def record(self, k, truth, effort, active):
        t = k * self.dt
        angle = np.where(self.upright, truth['beta'], truth['theta'])
        outside = np.abs(angle) > self.band
        self.last_outside = np.where(active & outside, k, self.last_outside)
        self.outside = np.where(active, outside, self.outside)
        steady = active & (t >= self.steady_after)
        self.square_sum += np.where(steady, angle * angle, 0.0)
        self.count += steady
        self.effort_min = np.where(active, np.minimum(self.effort_min, effort), self.effort_min)
        self.effort_max = np.where(active, np.maximum(self.effort_max, effort), self.effort_max)

    def finish(self):
        settled = ~(self.fell | self.outside)
        settle = np.where(settled, (self.last_outside + 1) * self.dt, math.inf)
        with np.errstate(invalid='ignore'):
            rms = np.where(self.count > 0, np.sqrt(self.square_sum / self.count), math.nan)
        return {'fell': self.fell, 'settle_time': settle, 'steady_rms': rms,
                'peak_effort': np.maximum(np.abs(self.effort_min), np.abs(self.effort_max)),
                'effort_min': self.effort_min, 'effort_max': self.effort_max}
