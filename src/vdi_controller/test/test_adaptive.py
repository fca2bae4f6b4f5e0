"""Unit tests of the adaptive controllers against hand-written laws and the plant equations."""

from dataclasses import dataclass
import math

import numpy as np
import pytest

from vdi_controller.adaptive import AccelerationController
from vdi_controller.adaptive import make_controller
from vdi_controller.adaptive import STATUS_ACTIVE
from vdi_controller.adaptive import STATUS_FALLEN
from vdi_controller.adaptive import STATUS_HOLD
from vdi_controller.adaptive import TorqueController
from vdi_controller.adaptive import true_parameters
from vdi_controller.two_axis import TwoAxisTorqueController
from vdi_estimator.estimate import STATUS_DEGRADED
from vdi_estimator.estimate import STATUS_INVALID
from vdi_estimator.estimate import STATUS_OK
from vdi_estimator.two_axis import TwoAxisEstimate
from vdi_sim.plant import Plant
from vdi_sim.plant import PlantParams

PLANT = PlantParams()


@dataclass
class Sample:
    """The estimate fields the controllers read."""

    theta: float
    theta_dot: float
    g_tilde: float = 9.81
    beta: float = 0.0
    status: int = STATUS_OK
    # the closed form's sd at 100 Hz, datasheet noise (0.735 deg): a noisy estimate
    theta_variance: float = math.radians(0.735) ** 2
    beta_variance: float = math.radians(0.735) ** 2


def random_samples(n, seed=1):
    rng = np.random.default_rng(seed)
    return [Sample(theta=rng.uniform(-0.5, 0.5), theta_dot=rng.uniform(-1.0, 1.0),
                   g_tilde=rng.uniform(8.0, 12.0), beta=rng.uniform(-0.8, 0.8))
            for _ in range(n)]


@pytest.mark.parametrize('params, name', [
    ({'alpha': 0.5}, 'alpha'),
    ({'alpha': 'fast'}, 'alpha'),
    ({'k': 0.4}, 'k'),
    ({'k': math.nan}, 'k'),
    ({'gamma': [1.0, 1.0]}, 'gamma'),
    ({'gamma': [1.0, -1.0, 1.0]}, 'gamma'),
    ({'gamma': [1.0, math.inf, 1.0]}, 'gamma'),
    ({'theta_hat_initial': [0.0, 0.0]}, 'theta_hat_initial'),
    ({'theta_hat_min': [0.0, 1.0, 0.0]}, 'theta_hat_min'),
    ({'theta_hat_max': [0.0, -1.0, 0.0]}, 'theta_hat_initial'),
    ({'theta_hat_max': [math.nan, 1.0, 1.0]}, 'theta_hat_max'),
    ({'effort_limit': 0.0}, 'effort_limit'),
    ({'effort_limit': -math.inf}, 'effort_limit'),
    ({'max_inclination': math.pi / 2}, 'max_inclination'),
    ({'max_inclination': 0.0}, 'max_inclination'),
])
def test_invalid_torque_parameters_are_named(params, name):
    with pytest.raises(ValueError, match=name):
        TorqueController(**params)


@pytest.mark.parametrize('params, name', [
    ({'acceleration_target': 'sideways'}, 'acceleration_target'),
    ({'gamma': [25.0] * 3}, 'gamma'),
    ({'gravity': 0.0}, 'gravity'),
])
def test_invalid_acceleration_parameters_are_named(params, name):
    with pytest.raises(ValueError, match=name):
        AccelerationController(**params)


def test_make_controller_modes_and_defaults():
    torque = make_controller('torque', acceleration_target='upright', alpha=None, k=3.0)
    assert isinstance(torque, TorqueController)
    assert (torque.alpha, torque.k) == (4.0, 3.0)
    assert list(torque.gamma) == [1e3] * 3
    accel = make_controller('acceleration', acceleration_target='upright', gamma=None)
    assert accel.acceleration_target == 'upright'
    assert (accel.alpha, accel.k, list(accel.gamma)) == (1.0, 4.0, [25.0] * 4)
    assert math.isinf(accel.effort_limit)
    with pytest.raises(ValueError, match='mode'):
        make_controller('position')


def test_torque_law_and_euler_step_match_the_spec():
    gamma = np.array([10.0, 20.0, 30.0])
    controller = TorqueController(gamma=gamma, theta_hat_initial=[1.0, 50.0, 80.0])
    theta_hat = np.array([1.0, 50.0, 80.0])
    t_prev = None
    for i, s in enumerate(random_samples(20)):
        t = 0.01 * i + 0.003 * (i % 3)  # uneven stamps: dt comes from successive t
        r = -s.theta_dot - 4.0 * s.theta
        y = np.array([s.theta_dot, -s.g_tilde * math.sin(s.theta), -4.0 * s.theta_dot])
        if t_prev is not None:  # the first call has no interval, so no adaptation
            theta_hat = theta_hat + gamma * y * r * (t - t_prev)
        t_prev = t
        out = controller.update(t, s)
        assert out.status == STATUS_ACTIVE and not out.saturated
        assert out.error == -s.theta and out.filtered_error == pytest.approx(r)
        assert out.theta_hat == pytest.approx(tuple(theta_hat), rel=1e-12)
        assert out.effort == pytest.approx(y @ theta_hat + 2.0 * r, rel=1e-12)


def plant_at(actuation, beta, omega):
    plant = Plant(PLANT, actuation)
    plant.reset(beta, omega)
    return plant


def test_torque_law_with_exact_parameters_gives_the_spec_error_dynamics():
    # I_O r_dot = Y Theta_tilde - k r, so with Theta_hat = Theta: I_O r_dot = -k r.
    theta_exact = true_parameters('torque', PLANT)
    controller = TorqueController(gamma=[0.0] * 3, theta_hat_initial=theta_exact)
    for s in random_samples(10):
        truth = plant_at('torque', s.theta, s.theta_dot).truth(0.0)
        sample = Sample(truth.theta, truth.omega, truth.g_tilde)
        out = controller.update(0.0, sample)
        omega_dot = plant_at('torque', s.theta, s.theta_dot).truth(out.effort).omega_dot
        r_dot = -omega_dot - 4.0 * s.theta_dot
        assert PLANT.inertia_base * r_dot == pytest.approx(-2.0 * out.filtered_error, abs=1e-9)


def test_acceleration_upright_law_gives_the_spec_error_dynamics():
    # (A r_dot + A_dot r / 2) / r_C = Y Theta + cos(beta) F_C = -k r with Theta_hat = Theta:
    # checks the regressor, including the 1/2 on A_dot, against the plant's equations.
    theta_exact = true_parameters('acceleration', PLANT)
    controller = AccelerationController('upright', gamma=[0.0] * 4,
                                        theta_hat_initial=theta_exact, gravity=PLANT.gravity)
    m, r_c, i_c = PLANT.mass, PLANT.com_distance, PLANT.inertia_com
    for s in random_samples(10):
        beta, omega = s.beta, s.theta_dot
        out = controller.update(0.0, Sample(theta=0.0, theta_dot=omega, beta=beta))
        omega_dot = plant_at('acceleration', beta, omega).truth(out.effort).omega_dot
        inertia = i_c + m * r_c ** 2 * math.sin(beta) ** 2
        inertia_dot = 2.0 * m * r_c ** 2 * math.sin(beta) * math.cos(beta) * omega
        r = out.filtered_error
        r_dot = -omega_dot - omega
        lhs = (inertia * r_dot + 0.5 * inertia_dot * r) / r_c
        assert lhs == pytest.approx(-4.0 * r, abs=1e-9)


def test_acceleration_dea_target_regulates_theta():
    controller = AccelerationController('dea')
    out = controller.update(0.0, Sample(theta=0.1, theta_dot=0.2, beta=0.5))
    assert out.error == -0.1 and out.filtered_error == pytest.approx(-0.2 - 0.1)
    upright = AccelerationController('upright')
    out = upright.update(0.0, Sample(theta=0.1, theta_dot=0.2, beta=0.5))
    assert out.error == -0.5 and out.filtered_error == pytest.approx(-0.2 - 0.5)


def test_saturation_flag_is_honest():
    limited = TorqueController(effort_limit=150.0, theta_hat_initial=[0.0, 100.0, 150.0])
    free = TorqueController(theta_hat_initial=[0.0, 100.0, 150.0])
    seen = set()
    t = 0.0
    for s in random_samples(200, seed=3):
        t += 0.01
        a, b = limited.update(t, s), free.update(t, s)
        assert a.effort_unsaturated == b.effort  # same adaptation, same law
        assert a.effort == min(max(b.effort, -150.0), 150.0)
        assert a.saturated == (abs(b.effort) > 150.0)
        seen.add(a.saturated)
    assert seen == {True, False}


def test_freeze_when_saturated_keeps_theta_hat():
    controller = TorqueController(effort_limit=1.0, freeze_when_saturated=True)
    controller.update(0.0, Sample(0.3, 0.0))
    out = controller.update(0.01, Sample(0.3, 0.0))
    assert out.saturated and out.theta_hat == (0.0, 0.0, 0.0)
    unfrozen = TorqueController(effort_limit=1.0)
    unfrozen.update(0.0, Sample(0.3, 0.0))
    assert unfrozen.update(0.01, Sample(0.3, 0.0)).theta_hat[1] > 0.0


def test_projection_keeps_theta_hat_in_the_box():
    low, high = np.array([0.0, 0.0, 0.0]), np.array([5.0, 200.0, 300.0])
    controller = TorqueController(theta_hat_min=low, theta_hat_max=high)
    t = 0.0
    hits = np.zeros(3, dtype=bool)
    for s in random_samples(300, seed=5):
        t += 0.01
        theta_hat = np.array(controller.update(t, s).theta_hat)
        assert np.all(theta_hat >= low) and np.all(theta_hat <= high)
        hits |= (theta_hat == low) | (theta_hat == high)
    assert hits.all()  # every component reached a bound, so the clip was exercised


def test_projection_stops_outward_motion_only():
    controller = TorqueController(gamma=[0.0, 1e3, 0.0], theta_hat_initial=[0.0, 10.0, 0.0],
                                  theta_hat_max=[math.inf, 10.0, math.inf])
    # theta > 0 at rest: r = -4 theta, Y2 = -g sin(theta), so the rate of m r_C is positive.
    controller.update(0.0, Sample(0.1, 0.0))
    assert controller.update(0.01, Sample(0.1, 0.0)).theta_hat[1] == 10.0
    inward = controller.update(0.02, Sample(0.1, -1.0))  # r = 0.6 > 0 with Y2 < 0: inward
    assert inward.theta_hat[1] < 10.0


@pytest.mark.parametrize('sample', [
    None,
    Sample(0.1, 0.0, status=STATUS_INVALID),
    Sample(math.nan, 0.0),
    Sample(0.1, math.inf),
    Sample(0.1, 0.0, g_tilde=math.nan),
])
def test_unusable_input_holds_and_restarts_the_time_reference(sample):
    controller = TorqueController()
    controller.update(0.0, Sample(0.1, 0.0))
    before = controller.update(0.01, Sample(0.1, 0.0)).theta_hat
    out = controller.update(0.02, sample)
    assert (out.status, out.effort, out.saturated) == (STATUS_HOLD, 0.0, False)
    assert out.theta_hat == before and out.message
    # No Euler step spans the hold: the next sample does not adapt.
    assert controller.update(5.0, Sample(0.1, 0.0)).theta_hat == before


def test_degraded_estimates_are_used():
    out = TorqueController().update(0.0, Sample(0.1, 0.0, status=STATUS_DEGRADED))
    assert out.status == STATUS_ACTIVE and out.effort != 0.0


def test_acceleration_mode_holds_without_beta():
    out = AccelerationController('dea').update(0.0, Sample(0.1, 0.0, beta=math.nan))
    assert out.status == STATUS_HOLD and out.effort == 0.0


def test_fallen_latches_until_reset():
    controller = TorqueController(max_inclination=math.radians(30.0))
    assert controller.update(0.0, Sample(math.radians(29.0), 0.0)).status == STATUS_ACTIVE
    out = controller.update(0.01, Sample(math.radians(31.0), 0.0))
    assert out.fallen and out.effort == 0.0
    assert controller.update(0.02, Sample(0.0, 0.0)).status == STATUS_FALLEN
    assert controller.update(0.03, None).status == STATUS_FALLEN
    controller.reset()
    assert controller.update(0.04, Sample(0.0, 0.0)).status == STATUS_ACTIVE


def test_acceleration_mode_falls_on_beta_not_theta():
    controller = AccelerationController('upright', max_inclination=math.radians(60.0))
    # Body upright on a hard-accelerating base: theta is large, beta is not.
    out = controller.update(0.0, Sample(math.radians(-70.0), 0.0, beta=0.0))
    assert out.status == STATUS_ACTIVE
    assert controller.update(0.01, Sample(0.0, 0.0, beta=math.radians(61.0))).fallen


def test_time_going_backwards_skips_one_step():
    controller = TorqueController()
    controller.update(1.0, Sample(0.1, 0.0))
    before = controller.update(1.01, Sample(0.1, 0.0)).theta_hat
    out = controller.update(0.0, Sample(0.1, 0.0))
    assert out.status == STATUS_ACTIVE and out.theta_hat == before and 'backwards' in out.message
    assert controller.update(0.01, Sample(0.1, 0.0)).theta_hat != before


def test_reset_restores_the_initial_estimate():
    controller = TorqueController(theta_hat_initial=[1.0, 2.0, 3.0])
    for t, s in enumerate(random_samples(5)):
        controller.update(0.01 * t, s)
    assert controller.theta_hat != (1.0, 2.0, 3.0)
    controller.reset()
    assert controller.theta_hat == (1.0, 2.0, 3.0)


# The settled gain set. A raw-error schedule (settle_filter 0) unless the test is the filter's.
SCHEDULE = {'gamma': [0.0] * 3, 'theta_hat_initial': [2.0, 106.0, 156.0], 'alpha': 4.0,
            'k': 800.0, 'settled_alpha': 1.5, 'settled_k': 3000.0, 'settle_band': 0.01,
            'release_band': 0.02, 'settle_dwell': 0.3, 'settle_filter': 0.0}


def torque_effort(sample, alpha, k, theta_hat=(2.0, 106.0, 156.0)):
    """Return the torque law of spec section 5 with these gains, written out."""
    r = -sample.theta_dot - alpha * sample.theta
    y = np.array([sample.theta_dot, -sample.g_tilde * math.sin(sample.theta),
                  -alpha * sample.theta_dot])
    return float(y @ np.array(theta_hat)) + k * r


def run(controller, thetas, start=0.0, dt=0.01):
    """Answer samples theta_i at rest, t = start + i dt; return the (settled, output) pairs."""
    answers = []
    for i, theta in enumerate(thetas):
        out = controller.update(start + i * dt, Sample(theta=theta, theta_dot=0.0))
        answers.append((controller.settled, out))
    return answers


def test_schedule_switches_after_the_dwell_and_back_beyond_the_release_band():
    controller = TorqueController(**SCHEDULE)
    # Inside the band from t = 0: settled from the first sample at least 0.3 s later (t =
    # 0.30 up to the rounding of 30 * 0.01, so sample 30 or 31), on the settled gains.
    answers = run(controller, [0.005] * 40)
    switch = [settled for settled, _ in answers].index(True)
    assert switch in (30, 31) and all(settled for settled, _ in answers[switch:])
    for i, (settled, out) in enumerate(answers):
        gains = (1.5, 3000.0) if settled else (4.0, 800.0)
        assert out.effort == torque_effort(Sample(0.005, 0.0), *gains), i
    # Between the bands it stays settled (hysteresis); beyond the release band the transient
    # gains return in the same sample; back in the band the dwell starts again.
    answers = run(controller, [0.015, -0.019, 0.021, 0.0, 0.0], start=0.4)
    assert [settled for settled, _ in answers] == [True, True, False, False, False]
    assert answers[2][1].effort == torque_effort(Sample(0.021, 0.0), 4.0, 800.0)
    answers = run(controller, [0.0] * 35, start=0.45)
    switch = 0.45 + 0.01 * [settled for settled, _ in answers].index(True)
    assert 0.73 - 1e-9 <= switch <= 0.74 + 1e-9   # in the band since t = 0.43


def test_schedule_restarts_with_the_time_reference():
    for interruption in (None, Sample(math.nan, 0.0)):
        controller = TorqueController(**SCHEDULE)
        run(controller, [0.0] * 40)
        assert controller.settled
        assert controller.update(0.4, interruption).status == STATUS_HOLD
        assert not controller.settled
        assert [settled for settled, _ in run(controller, [0.0] * 35, start=0.41)].index(
            True) in (30, 31)
    controller = TorqueController(**SCHEDULE)
    run(controller, [0.0] * 40)
    controller.reset()
    assert not controller.settled


def test_schedule_off_or_never_settled_is_the_fixed_law_bit_for_bit():
    # Off (both settled gains 0), settled gains equal to the transient ones, and a band no
    # sample enters: every output equals the fixed-gain controller's exactly.
    fixed = {**SCHEDULE, 'gamma': [10.0, 20.0, 30.0], 'settled_alpha': 0.0, 'settled_k': 0.0}
    variants = [{}, {'settled_alpha': 4.0, 'settled_k': 800.0},
                {'settled_alpha': 1.5, 'settled_k': 3000.0, 'settle_band': 1e-9}]
    samples = random_samples(60, seed=4)
    reference = TorqueController(**fixed)
    expected = [reference.update(0.01 * i, s) for i, s in enumerate(samples)]
    for variant in variants:
        controller = TorqueController(**{**fixed, **variant})
        assert [controller.update(0.01 * i, s) for i, s in enumerate(samples)] == expected
        assert not controller.settled
    assert not TorqueController(**fixed).scheduled


def test_schedule_filter_has_no_lag_and_removes_the_noise():
    # The complementary filter follows a ramp whose rate the law is given without lag: the
    # release comes at the first sample beyond the band, as with the raw error.
    controller = TorqueController(**{**SCHEDULE, 'settle_filter': 0.1})
    run(controller, [0.0] * 40)
    # theta = 0.15 (t - 0.39): the rate of each sample is that of the interval ending there.
    ramp = [Sample(theta=0.0015 * (i + 1), theta_dot=0.15) for i in range(30)]
    settled = []
    for i, sample in enumerate(ramp):
        controller.update(0.4 + 0.01 * i, sample)
        settled.append(controller.settled)
    assert settled.index(False) == 13   # theta 0.0195, then 0.021 > 0.02
    # White noise of sigma = settle_band at rest: the raw error leaves the band in a third of
    # the samples and never settles; filtered (sigma * sqrt(dt / (2 tau - dt)) = 0.23 sigma,
    # a 4.4 sigma band) it settles after the dwell and stays.
    noise = np.random.default_rng(5).normal(0.0, 0.01, 300)
    raw = TorqueController(**SCHEDULE)
    assert not any(settled for settled, _ in run(raw, noise))
    filtered = TorqueController(**{**SCHEDULE, 'settle_filter': 0.1})
    states = [settled for settled, _ in run(filtered, noise)]
    assert 30 <= states.index(True) <= 60 and all(states[states.index(True):])


def test_settled_law_regulates_the_filtered_error():
    # At rest the filter's error is the mean of the errors since the start (its memory, 0.5 s,
    # is longer than the 0.4 s run), and once settled the law acts on it, not on the sample's.
    controller = TorqueController(**{**SCHEDULE, 'settle_filter': 0.5})
    errors = np.random.default_rng(8).normal(0.0, 0.002, 40)
    answers = run(controller, errors)
    assert answers[-1][0]
    mean = float(np.mean(errors))
    settled, out = answers[-1]
    assert abs(out.error + mean) < 1e-15
    assert abs(out.effort - torque_effort(Sample(mean, 0.0), 1.5, 3000.0)) < 1e-9
    # Past its memory the gain is dt / settle_filter.
    controller = TorqueController(**{**SCHEDULE, 'settle_filter': 0.05})
    run(controller, [0.0] * 40)
    out = controller.update(0.4, Sample(theta=0.004, theta_dot=0.0))
    assert controller.settled
    assert abs(out.effort - torque_effort(Sample(0.004 * 0.01 / 0.05, 0.0), 1.5, 3000.0)) < 1e-9
    # Before it settles the law acts on the sample's own error.
    assert [out.error for _, out in answers[:29]] == [-e for e in errors[:29]]


def test_schedule_settles_only_on_an_estimate_noisier_than_settle_min_sd():
    # The fused estimator's sd (about 0.02 deg) is below the default settle_min_sd of 0.1 deg:
    # such a loop never settles, and it releases at once when the estimate turns quiet.
    quiet = math.radians(0.02) ** 2
    controller = TorqueController(**SCHEDULE)
    for i in range(100):
        controller.update(0.01 * i, Sample(0.0, 0.0, theta_variance=quiet))
        assert not controller.settled, i
    run(controller, [0.0] * 40, start=1.0)
    assert controller.settled
    controller.update(1.4, Sample(0.0, 0.0, theta_variance=quiet))
    assert not controller.settled
    # settle_min_sd 0: whatever the estimate reports. The upright target watches beta_variance.
    always = TorqueController(**{**SCHEDULE, 'settle_min_sd': 0.0})
    for i in range(40):
        always.update(0.01 * i, Sample(0.0, 0.0, theta_variance=0.0))
    assert always.settled
    upright = AccelerationController('upright', gamma=[0.0] * 4, settled_alpha=2.0,
                                     settle_filter=0.0)
    for i in range(40):
        upright.update(0.01 * i, Sample(0.0, 0.0, theta_variance=quiet))
    assert upright.settled
    upright.update(0.4, Sample(0.0, 0.0, beta_variance=quiet))
    assert not upright.settled


def test_two_axis_law_gates_each_axis_on_its_own_variance():
    # Each axis's TorqueController reads its own diagonal entry of the pair's covariance.
    def pair(roll_sd, pitch_sd):
        return TwoAxisEstimate(STATUS_OK, '', (0.0, 0.0, 1.0), 0.0, 0.0, 0.0, 0.0, 9.81,
                               (math.radians(roll_sd) ** 2, 0.0, 0.0, math.radians(pitch_sd) ** 2))
    law = TwoAxisTorqueController(**SCHEDULE)
    for i in range(40):
        law.update(0.01 * i, pair(0.735, 0.02))
    roll, pitch = law.axes
    assert roll.settled and not pitch.settled


def test_acceleration_mode_shares_the_schedule():
    controller = AccelerationController('upright', gamma=[0.0] * 4, settled_alpha=2.0,
                                        settle_filter=0.0)
    outputs = [controller.update(0.01 * i, Sample(theta=0.0, theta_dot=0.002, beta=0.005))
               for i in range(40)]
    assert controller.settled
    assert outputs[0].filtered_error == -0.002 - 1.0 * 0.005
    assert outputs[-1].filtered_error == -0.002 - 2.0 * 0.005


@pytest.mark.parametrize('params, name', [
    ({'settled_alpha': 0.5}, 'settled_alpha'),
    ({'settled_k': -1.0}, 'settled_k'),
    ({'settled_k': math.inf}, 'settled_k'),
    ({'release_band': 0.01}, 'release_band'),
    ({'settle_band': 0.0}, 'settle_band'),
    ({'settle_dwell': -0.1}, 'settle_dwell'),
    ({'settle_filter': math.nan}, 'settle_filter'),
    ({'settle_min_sd': -1e-3}, 'settle_min_sd'),
])
def test_invalid_schedule_parameters_are_named(params, name):
    with pytest.raises(ValueError, match=name):
        TorqueController(**{**SCHEDULE, **params})
