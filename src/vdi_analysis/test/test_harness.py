"""
Closed-loop tests against the spec's reference results and analytic truth.

Paper Table I with I_C = m L^2 / 12, datasheet noise and a 100 Hz loop unless a test says
otherwise; one fixed seed (the harness default), not chosen to pass.
"""

import math

import numpy as np
import pytest

from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_analysis.harness import settle_time
from vdi_controller.adaptive import AccelerationController
from vdi_controller.adaptive import STATUS_HOLD
from vdi_controller.adaptive import TorqueController
from vdi_controller.adaptive import true_parameters
from vdi_estimator.estimate import STATUS_INVALID
from vdi_sim.plant import PlantParams
from vdi_sim.profiles import make_profile

PLANT = PlantParams(mass=85.0, com_distance=1.25, inertia_com=85.0 * 1.8 ** 2 / 12.0,
                    damping=2.0)
QUIET = {'accel_noise_density': 0.0, 'gyro_noise_density': 0.0}
HALF_DEGREE = math.radians(0.5)


def torque(theta0_deg, **kwargs):
    return Scenario(mode='torque', initial_beta=math.radians(theta0_deg), plant=PLANT, **kwargs)


def acceleration(beta0_deg, target, **kwargs):
    return Scenario(mode='acceleration', initial_beta=math.radians(beta0_deg), plant=PLANT,
                    controller={'acceleration_target': target}, **kwargs)


def test_sampling_convention_and_determinism():
    result = run_closed_loop(torque(10.0, duration=1.0))
    # The truth at t_k carries the effort held since t_{k-1}; the first sample sees none.
    assert result.truth['effort'][0] == 0.0
    np.testing.assert_array_equal(result.truth['effort'][1:], result.effort[:-1])
    np.testing.assert_allclose(result.t, np.arange(101) / 100.0, rtol=0, atol=1e-12)
    again = run_closed_loop(torque(10.0, duration=1.0))
    np.testing.assert_array_equal(result.truth['theta'], again.truth['theta'])
    other = run_closed_loop(torque(10.0, duration=1.0, seed=1))
    assert not np.array_equal(result.truth['theta'], other.truth['theta'])


def test_settle_time_definition():
    t = np.arange(6.0)
    assert settle_time(t, np.array([5.0, 0.0, 2.0, 0.0, 0.0, 0.0]), 1.0) == 3.0
    assert settle_time(t, np.zeros(6), 1.0) == 0.0
    assert settle_time(t, np.array([0.0] * 5 + [2.0]), 1.0) == math.inf
    assert settle_time(t, np.zeros(6), 1.0, fell=True) == math.inf


def linearized_rms(result):
    """
    Return the steady theta RMS of the linearized loop driven by the closed form's theta noise.

    With the gains K_p = m^ r_C^ g + k alpha, c = K_d - K_d^ + alpha I_O^ + k reached by
    adaptation, var theta = sigma^2 / f_s * K_p^2 / (2 c (K_p - m r_C g)).
    """
    steady = result.t >= 0.5 * result.scenario.duration
    k_d_hat, mass_com_hat, inertia_hat = result.theta_hat[steady].mean(axis=0)
    g = PLANT.gravity
    stiffness = mass_com_hat * g + 2.0 * 4.0
    damping = PLANT.damping - k_d_hat + 4.0 * inertia_hat + 2.0
    sigma = result.scenario.accel_noise_density * math.sqrt(50.0) * math.sqrt(0.5 + 2 * 8 ** 2) / g
    return sigma * stiffness * math.sqrt(
        1.0 / (100.0 * 2.0 * damping * (stiffness - PLANT.mass * PLANT.com_distance * g)))


SEEDS = range(5)


@pytest.mark.parametrize('theta0', [7.0, 8.0, 9.0, 10.0])
def test_torque_mode_paper_angles(theta0):
    # Bands from seeds 0-9 (settle 1.47-1.78 s, peak up to 740 N m at 10 deg), with margin.
    results = [run_closed_loop(torque(theta0, seed=seed)) for seed in SEEDS]
    for result in results:
        assert not result.fell
        assert result.settle_time <= 2.0  # into +-0.5 deg and stays to the end
        assert result.peak_effort <= 900.0
    # One seed's RMS over 5 s of a slow loop scatters by +-45 % in variance: compare the mean
    # over seeds. It is 1.23 times the linearized prediction over seeds 0-9 (standard error
    # 0.14; the linearization neglects the adaptation's motion), 5 seeds: within 2.6 errors.
    ratios = [(r.steady_rms / linearized_rms(r)) ** 2 for r in results]
    assert 0.75 <= np.mean(ratios) <= 1.75


def test_torque_mode_ten_degrees_matches_the_spec_reference():
    # Spec section 5: into +-0.5 deg in 1.5-1.6 s, RMS 0.11-0.13 deg, torque -690..+630 N m
    # (one seed). Over seeds 0-9 the means are 1.56 s and 0.123 deg, their standard errors
    # 0.03 s and 0.008 deg: the bands are the spec's with two of those.
    results = [run_closed_loop(torque(10.0, seed=seed)) for seed in range(10)]
    assert 1.5 <= np.mean([r.settle_time for r in results]) <= 1.65
    assert 0.11 <= np.mean([math.degrees(r.steady_rms) for r in results]) <= 0.14
    for result in results:
        assert -760.0 <= result.effort_min <= -600.0 and 540.0 <= result.effort_max <= 720.0


# The acceleration-mode defaults of the ROS node (controller_node.PRESETS, not importable here
# without ROS): the paper's gains with the presets' bounds.
ACCELERATION_PRESET = {'alpha': 1.0, 'k': 4.0, 'gamma': [25.0] * 4,
                       'theta_hat_initial': [0.0] * 4, 'theta_hat_min': [0.0] * 4,
                       'theta_hat_max': [50.0, 500.0, 1000.0, 1000.0], 'effort_limit': 5000.0,
                       'max_inclination': 1.3}
# Seeds neither tuned on (0-4) nor used to validate (100-109).
HELD_OUT = (300, 301)


def noisy_acceleration(beta0_deg, target, seed):
    return Scenario(mode='acceleration', initial_beta=math.radians(beta0_deg), plant=PLANT,
                    seed=seed, controller={**ACCELERATION_PRESET, 'acceleration_target': target})


@pytest.mark.parametrize('beta0', [15.0, 20.0, 25.0, 30.0])
def test_acceleration_dea_target(beta0):
    quiet = run_closed_loop(acceleration(beta0, 'dea', **QUIET))
    assert not quiet.fell
    assert abs(quiet.truth['theta'][-1]) < HALF_DEGREE
    assert np.all(quiet.effort > 0.0)
    assert math.radians(47.0) < quiet.truth['beta'][-1] < math.radians(53.0)
    assert quiet.effort.max() < 3200.0
    for seed in HELD_OUT:
        noisy = run_closed_loop(noisy_acceleration(beta0, 'dea', seed))
        window = noisy.t >= 5.0
        assert not noisy.fell and noisy.t[-1] == noisy.scenario.duration
        # every sample on the DEA, the base force positive (applied and commanded)
        assert np.all(np.abs(noisy.truth['theta'][window]) < HALF_DEGREE)
        assert np.all(noisy.effort > 0.0)   # applied: the whole run, as before
        assert np.all(noisy.control['effort_unsaturated'][window] > 0.0)


@pytest.mark.parametrize('beta0', [15.0, 30.0])
def test_acceleration_dea_continuous_limit_matches_the_spec_reference(beta0):
    # Spec section 6: beta settles at 49-52 deg, F_C within 4..3000 N, a_h peaks at 32-37 and
    # settles at 11-13 m/s^2 (continuous time; at 100 Hz beta ends about 1 deg lower).
    result = run_closed_loop(acceleration(beta0, 'dea', rate_hz=1000.0, substeps=1, **QUIET))
    assert math.radians(49.0) <= result.truth['beta'][-1] <= math.radians(52.5)
    assert 3.0 <= result.effort_min and result.effort_max <= 3000.0
    a_h = result.truth['base_acceleration']
    assert 32.0 <= a_h.max() <= 37.0 and 11.0 <= a_h[-1] <= 13.0


@pytest.mark.parametrize('beta0', [10.0, 20.0, 30.0])
def test_acceleration_upright_target(beta0):
    quiet = run_closed_loop(acceleration(beta0, 'upright', **QUIET))
    assert not quiet.fell and abs(quiet.truth['beta'][-1]) < HALF_DEGREE
    assert quiet.effort_min > -600.0 and quiet.effort_max < 3600.0
    # The shipped centripetal_source ('accelerometers'): every sample upright from 6 s on, and
    # the base no longer accelerating (a_h RMS over the last 2 s).
    for seed in HELD_OUT:
        noisy = run_closed_loop(noisy_acceleration(beta0, 'upright', seed))
        assert not noisy.fell and noisy.t[-1] == noisy.scenario.duration
        assert np.all(np.abs(noisy.truth['beta'][noisy.t >= 6.0]) < HALF_DEGREE)
        a_h = noisy.truth['base_acceleration'][noisy.t >= noisy.t[-1] - 2.0]
        assert np.sqrt(np.mean(a_h ** 2)) <= 1.0


def test_square_wave_base_keeps_the_body_on_the_dea():
    period = 6.0
    nominal = np.array(true_parameters('torque', PLANT))
    low, high = np.zeros(3), 3.0 * nominal
    scenario = torque(0.0, duration=60.0,
                      base_profile=make_profile('square', amplitude=2.0, period=period),
                      controller={'theta_hat_min': low, 'theta_hat_max': high,
                                  'effort_limit': 1500.0})
    result = run_closed_loop(scenario)
    assert not result.fell
    ends = [np.searchsorted(result.t, t - 1e-9) - 1 for t in np.arange(3.0, 60.1, period / 2)]
    assert len(ends) == 20
    assert np.all(np.abs(result.truth['theta'][ends]) < HALF_DEGREE)
    # The DEA really stepped by 2 atan(2 / g) = 23 deg each half period.
    assert np.ptp(result.truth['phi']) == pytest.approx(2 * math.atan2(2.0, 9.81), rel=1e-6)
    assert np.all(result.theta_hat >= low) and np.all(result.theta_hat <= high)
    # Without projection the torque spikes grow from step to step (spec section 5): with it the
    # law's own demand (before the limit) at the last steps is no larger than at the first.
    demand = np.abs(result.control['effort_unsaturated'])
    step = int(round(period / 2 * 100.0))
    peaks = [demand[i:i + step].max() for i in range(0, len(demand) - step + 1, step)]
    assert max(peaks[-3:]) <= 1.1 * max(peaks[:3]), peaks


class PrintedSignTorqueController(TorqueController):
    """The paper's eq 24 as printed, T = Y theta_hat - k r (a sign slip)."""

    def _effort(self, theta_hat, regressor, filtered, *values):
        return super()._effort(theta_hat, regressor, filtered) - 2.0 * self.k * filtered


@pytest.mark.parametrize('controller_class, sign', [
    (TorqueController, -1.0), (PrintedSignTorqueController, 1.0)])
def test_printed_sign_diverges_and_corrected_converges(controller_class, sign):
    # With Theta_hat = Theta and Gamma = 0, I_O r_dot = -+ k r exactly: r(t) = r0 exp(-+k t / I_O).
    controller = controller_class(gamma=[0.0] * 3,
                                  theta_hat_initial=true_parameters('torque', PLANT))
    result = run_closed_loop(torque(7.0, **QUIET), controller=controller)
    r = -result.truth['omega'] - 4.0 * result.truth['theta']
    expected = np.exp(sign * 2.0 * result.t / PLANT.inertia_base)
    np.testing.assert_allclose(r / r[0], expected, rtol=2e-3)
    theta = np.abs(result.truth['theta'])
    assert (theta[-1] > 1.1 * theta[0]) if sign > 0 else (theta[-1] < 0.9 * theta[0])


def lyapunov_torque(result, gamma):
    theta, omega = result.truth['theta'], result.truth['omega']
    r, e = -omega - 4.0 * theta, -theta
    v = 0.5 * PLANT.inertia_base * r ** 2 + 0.5 * e ** 2
    if gamma:
        error = np.array(true_parameters('torque', PLANT)) - result.theta_hat
        v = v + 0.5 * np.sum(error ** 2, axis=1) / gamma
    # V_dot <= -(k - 1/2) r^2 - (alpha - 1/2) e^2, integrated with the trapezoid rule.
    dissipation = 1.5 * r ** 2 + 3.5 * e ** 2
    steps = 0.5 * (dissipation[1:] + dissipation[:-1]) * np.diff(result.t)
    bound = np.concatenate(([0.0], np.cumsum(steps)))
    return v, bound


def test_lyapunov_function_is_non_increasing_with_exact_parameters():
    controller = TorqueController(gamma=[0.0] * 3,
                                  theta_hat_initial=true_parameters('torque', PLANT))
    result = run_closed_loop(torque(10.0, duration=3.0, rate_hz=1000.0, substeps=1, **QUIET),
                             controller=controller)
    v, bound = lyapunov_torque(result, 0.0)
    assert np.all(np.diff(v) < 0.0)
    assert np.all(v - v[0] <= -bound + 1e-9)


def test_lyapunov_function_with_adaptation_is_non_increasing_up_to_sampling():
    result = run_closed_loop(torque(10.0, duration=3.0, rate_hz=1000.0, substeps=1, **QUIET))
    v, bound = lyapunov_torque(result, 1e3)
    assert np.max(np.diff(v) / v[:-1]) < 1e-4
    # An Euler step of theta_hat adds |delta theta_hat|^2 / (2 Gamma) > 0 to V, O(dt) in total:
    # with that removed the continuous-time dissipation inequality holds.
    euler = 0.5 * np.sum(np.diff(result.theta_hat, axis=0) ** 2, axis=1) / 1e3
    assert np.all(v - v[0] - np.concatenate(([0.0], np.cumsum(euler))) <= -bound + 1e-9)


@pytest.mark.parametrize('gamma', [0.0, 25.0])
def test_lyapunov_function_of_the_upright_target_is_non_increasing(gamma):
    exact = np.array(true_parameters('acceleration', PLANT))
    controller = AccelerationController('upright', gamma=[gamma] * 4,
                                        theta_hat_initial=exact if gamma == 0.0 else [0.0] * 4)
    scenario = acceleration(20.0, 'upright', duration=3.0, rate_hz=1000.0, substeps=1, **QUIET)
    result = run_closed_loop(scenario, controller=controller)
    beta, omega = result.truth['beta'], result.truth['omega']
    r, e = -omega - beta, -beta
    inertia = PLANT.inertia_com + PLANT.mass * PLANT.com_distance ** 2 * np.sin(beta) ** 2
    v = inertia * r ** 2 / (2.0 * PLANT.com_distance) + 0.5 * e ** 2
    if gamma:
        v = v + 0.5 * np.sum((exact - result.theta_hat) ** 2, axis=1) / gamma
    assert np.all(np.diff(v) <= 0.0)


def test_invalid_estimates_are_never_acted_on():
    # A heave beyond g makes the base's specific force vanish: the estimator reports INVALID.
    heave = make_profile('none', heave_amplitude=12.0, heave_period=2.0)
    result = run_closed_loop(torque(5.0, duration=3.0, base_profile=heave))
    invalid = result.estimate['status'] == STATUS_INVALID
    assert invalid.any() and not invalid.all()
    assert np.all(result.effort[invalid] == 0.0)
    assert np.all(result.control['status'][invalid] == STATUS_HOLD)
    assert np.all(result.control['status'][~invalid] != STATUS_HOLD)


def test_fall_stops_the_run():
    result = run_closed_loop(torque(40.0, duration=5.0, controller={'effort_limit': 100.0}))
    assert result.fell and math.isinf(result.settle_time)
    assert result.t[-1] < 5.0
    # The limit bound: the law asked for more than 100 N m, the applied effort was clipped.
    assert result.saturated.any() and np.max(np.abs(result.control['effort_unsaturated'])) > 100.0


# The fused estimator inside the loop, with the presets of the ROS configuration, on seeds the
# filter was not tuned on (it was tuned on 0-9).
TORQUE_PRESETS = {'alpha': 4.0, 'k': 2.0, 'gamma': [1e3] * 3, 'effort_limit': 1000.0,
                  'theta_hat_min': [0.0] * 3, 'theta_hat_max': [100.0, 1000.0, 2000.0],
                  'max_inclination': 1.2}
ACCELERATION_PRESETS = {'alpha': 1.0, 'k': 4.0, 'gamma': [25.0] * 4, 'effort_limit': 5000.0,
                        'theta_hat_min': [0.0] * 4, 'theta_hat_max': [50.0, 500.0, 1000.0, 1000.0],
                        'max_inclination': 1.3}
HELD_OUT_SEEDS = [100, 107, 113, 119]


def preset_torque(theta0_deg, estimator_mode, **kwargs):
    return torque(theta0_deg, controller=TORQUE_PRESETS, estimator_mode=estimator_mode,
                  **kwargs)


def degrees_rms(values):
    return math.degrees(math.sqrt(np.mean(np.square(values))))


@pytest.mark.parametrize('theta0', [5.0, 7.0, 10.0, 15.0])
def test_fused_torque_loop_is_as_quiet_as_open_loop(theta0):
    # Reference settle time: the same loop with an exact estimate (noise-free sensors, closed
    # form). An estimator's noise moves the settle time either way (the closed form's spreads by
    # -0.6..+2.8 s around it from 5 deg on seeds 0-9, where the exact loop overshoots to 0.55
    # deg, just outside the band), so a quiet estimator must match the exact loop, not the
    # closed form's luck.
    exact = run_closed_loop(preset_torque(theta0, 'closed_form', **QUIET))
    for seed in HELD_OUT_SEEDS:
        result = run_closed_loop(preset_torque(theta0, 'fused', seed=seed))
        assert not result.fell
        late = result.t >= 5.0
        error = result.estimate['theta'][late] - result.truth['theta'][late]
        # Issue 12's acceptance: 0.03 deg RMS is 3x the open-loop floor of 0.010 deg on a still
        # body (spec 3b) and 0.15 deg max is 5 of the closed form's floor sigma after l w_dot is
        # removed (sigma_a / sqrt(2) / g = 0.046 deg at 100 Hz) over 500 samples (3.3 sigma).
        assert degrees_rms(error) <= 0.03
        assert math.degrees(np.max(np.abs(error))) <= 0.15
        assert degrees_rms(result.truth['theta'][late]) <= 0.04
        assert result.settle_time <= exact.settle_time + 0.1


@pytest.mark.parametrize('theta0', [5.0, 10.0])
def test_fused_torque_loop_not_told_the_effort_never_worse_than_closed_form(theta0):
    # An estimator no controller sends the effort to: the controller's ω̇ steps, every sample,
    # are unknown to it (also without an actuation at all).
    for seed in HELD_OUT_SEEDS:
        runs = [run_closed_loop(preset_torque(theta0, 'closed_form', seed=seed))] + [
            run_closed_loop(preset_torque(theta0, 'fused', seed=seed, **untold))
            for untold in ({'estimator_told_effort': False}, {'estimator': {'actuation': None}})]
        assert not any(result.fell for result in runs)
        late = runs[0].t >= 5.0
        errors = [degrees_rms(r.estimate['theta'][late] - r.truth['theta'][late]) for r in runs]
        angles = [degrees_rms(r.truth['theta'][late]) for r in runs]
        for fused in (1, 2):
            assert errors[fused] <= errors[0] and angles[fused] <= angles[0]
            assert math.isfinite(runs[fused].settle_time)


def last_two_seconds(result):
    late = result.t >= result.t[-1] - 2.0
    angle = result.regulated[late]
    return degrees_rms(angle), math.degrees(np.max(np.abs(angle)))


def acceleration_runs(target, beta0, seed):
    return [run_closed_loop(Scenario(
        mode='acceleration', initial_beta=math.radians(beta0), plant=PLANT, seed=seed,
        estimator_mode=mode, controller={**ACCELERATION_PRESETS, 'acceleration_target': target}))
        for mode in ('closed_form', 'fused')]


@pytest.mark.parametrize('target, beta0', [('dea', 15.0), ('dea', 30.0), ('upright', 10.0),
                                           ('upright', 30.0)])
def test_fused_acceleration_loop_never_worse_than_closed_form(target, beta0):
    for seed in HELD_OUT_SEEDS[:2]:
        runs = acceleration_runs(target, beta0, seed)
        closed, fused = runs
        assert not closed.fell and not fused.fell
        # θ and g̃ of the fused estimate are closer to truth than the closed form's (θ̇ has no
        # truth here: the DEA steps with every effort step)
        for name in ('theta', 'g_tilde'):
            late = fused.t >= 2.0
            errors = [np.sqrt(np.mean((r.estimate[name] - r.truth[name])[late] ** 2))
                      for r in runs]
            assert errors[1] <= errors[0]


@pytest.mark.parametrize('target, beta0', [('dea', 30.0), ('upright', 10.0)])
def test_fused_acceleration_loop_not_told_the_effort_never_worse_than_closed_form(target, beta0):
    for seed in HELD_OUT_SEEDS[:2]:
        runs = [run_closed_loop(Scenario(
            mode='acceleration', initial_beta=math.radians(beta0), plant=PLANT, seed=seed,
            estimator_mode=mode, estimator_told_effort=False,
            controller={**ACCELERATION_PRESETS, 'acceleration_target': target}))
            for mode in ('closed_form', 'fused')]
        assert not any(result.fell for result in runs)
        late = runs[0].t >= 2.0
        errors = [degrees_rms(r.estimate['theta'][late] - r.truth['theta'][late]) for r in runs]
        assert errors[1] <= errors[0]
        (cf_rms, cf_max), (rms, peak) = map(last_two_seconds, runs)
        assert rms <= cf_rms and peak <= cf_max


# Issue 11's acceptance: per seed, the fused loop's regulated angle (RMS and max over the last
# 2 s) is no worse than the closed form's. The upright law reads only beta and omega, which
# fused takes from its closed form in acceleration mode (the shared GravityAngleFilter, the
# gyro rate), so there the two loops are the same loop; the dea law reads theta, fused's own.
@pytest.mark.parametrize('target, beta0', [('dea', 15.0), ('dea', 30.0), ('upright', 10.0),
                                           ('upright', 30.0)])
def test_fused_acceleration_loop_regulated_angle_never_worse_than_closed_form(target, beta0):
    for seed in HELD_OUT_SEEDS[:2]:
        (cf_rms, cf_max), (rms, peak) = map(last_two_seconds,
                                            acceleration_runs(target, beta0, seed))
        assert rms <= cf_rms and peak <= cf_max


@pytest.mark.parametrize('edge', [None, 0.05])
def test_fused_square_wave_base_ends_no_worse_than_closed_form(edge):
    # +-2 m/s^2 square wave of period 4 s: the DEA steps by 23 deg every 2 s
    kind = 'square' if edge is None else 'smooth_square'
    profile = make_profile(kind, amplitude=2.0, period=4.0, edge=edge or 0.05)
    ends = [int(round(100.0 * half)) - 1 for half in np.arange(4.0, 20.1, 2.0)]
    for seed in HELD_OUT_SEEDS[:2]:
        worst = []
        for mode in ('closed_form', 'fused'):
            result = run_closed_loop(preset_torque(10.0, mode, seed=seed, duration=20.0,
                                                   base_profile=profile))
            assert not result.fell
            worst.append(np.max(np.abs(result.truth['theta'][ends])))
        assert worst[1] <= worst[0]
