"""Two-axis balance through the MuJoCo plant, and the planar loop on MuJoCo against the builtin."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from vdi_analysis.two_axis_harness import CONE, run_two_axis
from vdi_controller.adaptive import STATUS_ACTIVE, STATUS_FALLEN, STATUS_HOLD, TorqueController
from vdi_controller.presets import PRESETS
from vdi_controller.two_axis import MSG_OTHER_AXIS_FALLEN, TwoAxisTorqueController
from vdi_estimator.closed_form import ClosedFormEstimator
from vdi_estimator.estimate import STATUS_INVALID, STATUS_OK
from vdi_estimator.two_axis import TwoAxisEstimate
from vdi_sim.mujoco_plant import MujocoPlant
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import Geometry, SensorSimulator

RATE_HZ = 100.0


def planar_loop(plant_kind, beta0=math.radians(10.0), duration=10.0, seed=0):
    """Return θ per sample of the torque loop (ROS preset, closed form) on one plant."""
    geometry = Geometry()
    sensors = SensorSimulator(geometry, 9.81, RATE_HZ, seed=seed)
    if plant_kind == 'builtin':
        plant = Plant(PlantParams(), beta=beta0)
    else:
        plant = MujocoPlant(pitch=beta0)
        # The same draw of 9 normals per sample (front, rear, gyro xyz) as SensorSimulator.
        rng = np.random.default_rng(seed)
    estimator = ClosedFormEstimator(geometry)
    controller = TorqueController(**PRESETS['torque'])
    thetas = []
    effort = 0.0
    for k in range(int(duration * RATE_HZ) + 1):
        t = k / RATE_HZ
        if plant_kind == 'builtin':
            truth = plant.truth(effort)
            r = sensors.sample(truth)
            front, rear, gyro = r.front, r.rear, r.gyro
        else:
            truth = plant.truth((0.0, effort)).planar()
            front, rear, _, gyro = plant.readings()
            noise = sensors._sigmas * rng.standard_normal(9)
            front, rear, gyro = front + noise[0:3], rear + noise[3:6], gyro + noise[6:9]
        estimate = estimator.update(t, front, rear, gyro[1], sensors.accel_sigma ** 2,
                                    sensors.gyro_sigma ** 2)
        effort = controller.update(t, estimate).effort
        thetas.append(truth.theta)
        if plant_kind == 'builtin':
            plant.step(effort, 1.0 / RATE_HZ, 4)
        else:
            plant.step((0.0, effort), 1.0 / RATE_HZ, 4)
    return np.array(thetas)


def test_planar_loop_on_mujoco_matches_the_builtin_loop():
    builtin = planar_loop('builtin')
    mujoco = planar_loop('mujoco')
    # The loop itself must do its job (spec 5: into ±0.5° within 1.5–1.6 s from 7–10°).
    assert np.abs(builtin[200:]).max() < math.radians(0.5)
    rms = math.sqrt(np.mean((mujoco - builtin) ** 2))
    assert rms < math.radians(0.05)


@pytest.mark.parametrize('seed', [0, 7])
def test_two_axis_balance_from_roll_6_pitch_8_on_a_still_base(seed):
    run = run_two_axis(math.radians(6.0), math.radians(8.0), duration=10.0, seed=seed)
    assert not run.fell
    assert run.settling_time(CONE) < 2.5
    # The limit of the preset is 1000 N m; the recovery needs far less (static torque 145 N m).
    assert np.abs(run.effort).max() < 1000.0


def test_two_axis_balance_on_a_ship_like_base_stays_up():
    ship = make_profile('sine', 1.5, 5.0, heave_amplitude=1.0, heave_period=4.0,
                        sway_amplitude=1.0, sway_period=7.0)
    run = run_two_axis(duration=10.0, profile=ship, seed=1)
    assert not run.fell
    # A body held plumb would be tilted from the DEA by the DEA's own tilt from vertical (up to
    # 11°); balancing on the DEA must do better than that, in RMS and at its worst.
    late = run.t >= 2.5
    a_x, a_y, a_z = np.array([ship.three_axis(t) for t in run.t[late]]).T
    plumb = np.arctan2(np.hypot(a_x, a_y), 9.81 + a_z)
    assert np.sqrt(np.mean(run.tilt[late] ** 2)) < np.sqrt(np.mean(plumb ** 2))
    assert run.tilt[late].max() < plumb.max()


def test_without_left_the_loop_still_balances():
    run = run_two_axis(duration=6.0, seed=2, left=False)
    assert not run.fell
    assert np.degrees(run.tilt[run.t >= 4.0]).max() < 1.5


def estimate(roll, pitch, roll_rate=0.0, pitch_rate=0.0, g_tilde=9.81, status=STATUS_OK):
    return TwoAxisEstimate(status, '', (0.0, 0.0, 1.0), roll, pitch, roll_rate, pitch_rate,
                           g_tilde, (0.0,) * 4)


def test_each_axis_is_the_planar_law_with_its_gravity():
    controller = TwoAxisTorqueController(shared_parameters=False, **PRESETS['torque'])
    roll_axis = TorqueController(**PRESETS['torque'])
    pitch_axis = TorqueController(**PRESETS['torque'])
    for k, (roll, pitch) in enumerate(((0.1, 0.2), (0.09, 0.18), (0.08, 0.17))):
        out = controller.update(k / RATE_HZ, estimate(roll, pitch, -1.0, -2.0))
        # Roll: gravity torque m r_C g̃ cos(pitch) sin(roll); pitch: m r_C g̃ sin(pitch).
        expected_roll = roll_axis.update(k / RATE_HZ, SimpleNamespace(
            status=STATUS_OK, theta=roll, theta_dot=-1.0, g_tilde=9.81 * math.cos(pitch)))
        expected_pitch = pitch_axis.update(k / RATE_HZ, SimpleNamespace(
            status=STATUS_OK, theta=pitch, theta_dot=-2.0, g_tilde=9.81))
        assert out.effort == (expected_roll.effort, expected_pitch.effort)


def test_shared_parameters_are_adapted_by_both_axes():
    controller = TwoAxisTorqueController(**PRESETS['torque'])
    # Reference: Θ̂ += Γ (Y_x r_x + Y_y r_y) dt with the section 5 regressor, written here.
    gamma, alpha = np.array(PRESETS['torque']['gamma']), PRESETS['torque']['alpha']
    theta_hat = np.zeros(3)
    samples = ((0.1, 0.2, -1.0, -2.0), (0.09, 0.18, -0.9, -1.9), (0.08, 0.16, -0.8, -1.8))
    for k, (roll, pitch, roll_rate, pitch_rate) in enumerate(samples):
        out = controller.update(k / RATE_HZ, estimate(roll, pitch, roll_rate, pitch_rate))
        if k:
            for angle, rate, g in ((roll, roll_rate, 9.81 * math.cos(pitch)),
                                   (pitch, pitch_rate, 9.81)):
                regressor = np.array([rate, -g * math.sin(angle), -alpha * rate])
                theta_hat = np.clip(theta_hat + gamma * regressor * (-rate - alpha * angle)
                                    / RATE_HZ, PRESETS['torque']['theta_hat_min'],
                                    PRESETS['torque']['theta_hat_max'])
        np.testing.assert_allclose(out.pitch.theta_hat, theta_hat, rtol=1e-12)
        assert out.roll.theta_hat != out.pitch.theta_hat or k == 0
    # Both axes answer with the same (pitch-updated) estimate from the next sample on.
    assert controller.axes[0].theta_hat == controller.axes[1].theta_hat


def test_one_axis_down_stops_both():
    controller = TwoAxisTorqueController(**PRESETS['torque'])
    out = controller.update(0.0, estimate(0.05, 1.3))
    assert out.fallen and out.effort == (0.0, 0.0)
    assert out.roll.status == STATUS_FALLEN and out.roll.message == MSG_OTHER_AXIS_FALLEN
    out = controller.update(0.01, estimate(0.05, 0.0))
    assert out.fallen and out.effort == (0.0, 0.0)
    controller.reset()
    assert controller.update(0.02, estimate(0.05, 0.0)).roll.status == STATUS_ACTIVE


def test_invalid_estimates_hold_both_axes():
    controller = TwoAxisTorqueController(**PRESETS['torque'])
    for value in (None, estimate(math.nan, math.nan, status=STATUS_INVALID)):
        out = controller.update(0.0, value)
        assert (out.roll.status, out.pitch.status) == (STATUS_HOLD, STATUS_HOLD)
        assert out.effort == (0.0, 0.0)
