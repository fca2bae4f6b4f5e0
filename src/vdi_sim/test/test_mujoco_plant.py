"""MuJoCo plant against rigid-body kinematics written here and the builtin planar plant."""

import math
import re

import numpy as np
import pytest
from vdi_sim.mujoco_plant import default_model_file, MujocoPlant
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.profiles import make_profile, Sum
from vdi_sim.sensors import Geometry, SensorSimulator, TwoAxisSensorNoise

G = 9.81
SHIP = make_profile('sine', 1.5, 5.0, heave_amplitude=1.0, heave_period=4.0,
                    sway_amplitude=1.0, sway_period=7.0)


def rotation(roll, pitch):
    """Return Ry(pitch) Rx(roll), the body's orientation for the packaged hinge order."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    return np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) @ np.array(
        [[1, 0, 0], [0, cr, -sr], [0, sr, cr]])


def holding(angle, rate, k):
    """Return a PD torque that keeps the body up (m r_C g = 1042 N m/rad) plus a wobble."""
    return -1500.0 * angle - 400.0 * rate + 80.0 * math.sin(0.1 * k)


def joint_state(plant):
    """Return (roll, pitch, roll_rate, pitch_rate) of the hinges (packaged model)."""
    q, v = plant._qpos, plant._qvel
    return q[4], q[3], v[4], v[3]


def expected_readings(truth, roll, pitch, geometry=Geometry(), left_offset=0.25, gravity=G):
    """Return section 9's (front, rear, left, gyro): f_O + ω̇ × r + ω × (ω × r), body frame."""
    f_o = rotation(roll, pitch).T @ (np.array(truth.base_acceleration) + (0, 0, gravity))
    omega, omega_dot = np.array(truth.omega), np.array(truth.omega_dot)
    distance, half = geometry.sensor_distance, geometry.sensor_baseline / 2
    out = []
    for r in ((half, 0, distance), (-half, 0, distance), (0, left_offset, distance)):
        out.append(f_o + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r)))
    return (*out, omega)


def test_readings_are_the_rigid_body_specific_forces_of_a_3d_motion():
    plant = MujocoPlant(profile=SHIP, roll=0.2, pitch=-0.3, roll_rate=0.5, pitch_rate=-0.4)
    for k in range(200):
        roll, pitch, roll_rate, pitch_rate = joint_state(plant)
        effort = (holding(roll, roll_rate, k), holding(pitch, pitch_rate, 2 * k))
        truth = plant.truth(effort)
        # Body rate of R = Ry(p) Rx(r): ω_b = (ṙ, cos r ṗ, −sin r ṗ).
        np.testing.assert_allclose(truth.omega, (roll_rate, math.cos(roll) * pitch_rate,
                                                 -math.sin(roll) * pitch_rate), atol=1e-12)
        expected = expected_readings(truth, roll, pitch)
        for got, want in zip(plant.readings(), expected):
            np.testing.assert_allclose(got, want, atol=1e-9)
        assert truth.base_acceleration == pytest.approx(SHIP.three_axis(truth.t), abs=1e-12)
        assert (truth.gravity_roll, truth.gravity_pitch) == pytest.approx((roll, pitch),
                                                                          abs=1e-12)
        plant.step(effort, 0.01, 2)
    assert not truth.fallen


def test_angular_acceleration_obeys_the_universal_joint_dynamics():
    # Lagrange in (r, p), still base: I_O r̈ + (I_O − I_z) s c ṗ² = m r_C g s cos p − K_d ṙ + T_x,
    # with ω_b = (ṙ, c ṗ, −s ṗ) and the torque (T_x, T_y) about x_b, y_b.
    p = PlantParams()
    i_o, i_z = p.inertia_base, 0.5 * p.mass * 0.05 ** 2
    roll, pitch, roll_rate, pitch_rate = 0.3, 0.2, 0.4, -0.6
    effort = (120.0, -70.0)
    plant = MujocoPlant(roll=roll, pitch=pitch, roll_rate=roll_rate, pitch_rate=pitch_rate)
    truth = plant.truth(effort)
    s, c = math.sin(roll), math.cos(roll)
    roll_acc = (p.mass * p.com_distance * G * s * math.cos(pitch) - p.damping * roll_rate
                + effort[0] - (i_o - i_z) * s * c * pitch_rate ** 2) / i_o
    assert truth.omega_dot[0] == pytest.approx(roll_acc, rel=1e-9)


def noise_free_planar_pair(profile, beta, substeps=4):
    params = PlantParams()
    sensors = SensorSimulator(Geometry(), G, 100.0, 0.0, 0.0)
    return (MujocoPlant(profile=profile, pitch=beta),
            Plant(params, 'torque', profile, beta), sensors)


@pytest.mark.parametrize('profile', [None, make_profile('sine', 2.0, 3.0, 1.0, 2.0),
                                     make_profile('square', 2.0, 4.0)])
def test_planar_motion_equals_the_builtin_plant_and_sensors(profile):
    mujoco_plant, builtin, sensors = noise_free_planar_pair(profile, 0.17)
    worst = 0.0
    for k in range(300):
        effort = holding(builtin.beta, builtin.omega, k)
        truth = mujoco_plant.truth((0.0, effort))
        reference = builtin.truth(effort)
        planar = truth.planar()
        for name in ('beta', 'omega', 'omega_dot', 'theta', 'phi', 'g_tilde', 'base_position',
                     'base_velocity', 'base_acceleration', 'base_vertical_acceleration'):
            assert getattr(planar, name) == pytest.approx(getattr(reference, name), abs=1e-6)
        readings = sensors.sample(reference)
        front, rear, left, gyro = mujoco_plant.readings()
        for got, want in ((front, readings.front), (rear, readings.rear), (gyro, readings.gyro)):
            worst = max(worst, float(np.abs(got - want).max()))
        assert truth.roll == 0.0 and truth.roll_rate == 0.0 and not truth.fallen
        mujoco_plant.step((0.0, effort), 0.01, 4)
        builtin.step(effort, 0.01, 4)
    assert worst < 1e-6


def test_a_users_model_with_the_same_site_names_works(tmp_path):
    text = open(default_model_file()).read()
    # Another body: lighter, centre of mass lower, sensors elsewhere; renamed parts, a gear of
    # 2 on the roll motor, sensors declared in another order, one more geom.
    text = text.replace('mass="85" diaginertia="22.95 22.95 0.10625"',
                        'mass="70" diaginertia="18 18 0.2"').replace(
        'pos="0 0 1.25"', 'pos="0 0 1.1"')
    text = re.sub(r'name="vdi_front" pos="[^"]*"', 'name="vdi_front" pos="0.15 0 1.8"', text)
    text = re.sub(r'name="vdi_rear" pos="[^"]*"', 'name="vdi_rear" pos="-0.15 0 1.8"', text)
    text = re.sub(r'name="vdi_left" pos="[^"]*"', 'name="vdi_left" pos="0 0.2 1.8"', text)
    text = text.replace('name="vdi_body"', 'name="torso"').replace('name="roll"', 'name="hx"')
    text = text.replace('joint="roll"', 'joint="hx" gear="2"')
    text = text.replace('<accelerometer name="front" site="vdi_front"/>', '')
    text = text.replace('<gyro name="gyro" site="vdi_gyro"/>',
                        '<gyro name="gyro" site="vdi_gyro"/>\n    '
                        '<accelerometer name="front" site="vdi_front"/>')
    text = text.replace('<site name="vdi_gyro"', '<geom type="sphere" size="0.1" pos="0 0 1.8"/>'
                        '\n          <site name="vdi_gyro"')
    path = tmp_path / 'user.xml'
    path.write_text(text)
    plant = MujocoPlant(str(path), profile=SHIP, roll=0.1, pitch=0.2)
    geometry, left_offset = plant.geometry
    assert (geometry.sensor_distance, geometry.sensor_baseline, left_offset) == pytest.approx(
        (1.8, 0.3, 0.2))
    assert (plant.params.mass, plant.params.com_distance, plant.params.inertia_com) == (
        pytest.approx(70.0), pytest.approx(1.1), pytest.approx(18.0))
    for k in range(100):
        roll, pitch, roll_rate, pitch_rate = joint_state(plant)
        effort = (holding(roll, roll_rate, k), holding(pitch, pitch_rate, k))
        truth = plant.truth(effort)
        for got, want in zip(plant.readings(),
                             expected_readings(truth, roll, pitch, geometry, left_offset)):
            np.testing.assert_allclose(got, want, atol=1e-9)
        plant.step(effort, 0.01, 2)
    assert not truth.fallen
    # The planar user plant is the builtin plant with its parameters.
    planar_user = MujocoPlant(str(path), pitch=0.1)
    builtin = Plant(PlantParams(mass=70.0, com_distance=1.1, inertia_com=18.0), beta=0.1)
    for k in range(100):
        effort = holding(builtin.beta, builtin.omega, k)
        planar_user.step((0.0, effort), 0.01, 4)
        builtin.step(effort, 0.01, 4)
    assert not builtin.fallen
    planar = planar_user.truth((0.0, effort)).planar()
    assert planar.beta == pytest.approx(builtin.beta, abs=1e-9)


def test_parameters_written_into_the_model_give_the_builtin_plant():
    params = PlantParams(mass=60.0, com_distance=1.0, inertia_com=15.0, damping=5.0,
                         gravity=9.7)
    geometry = Geometry(1.5, 0.2)
    plant = MujocoPlant(params=params, geometry=geometry, left_offset=0.3, pitch=-0.2)
    assert plant.geometry == (geometry, pytest.approx(0.3))
    assert plant.params.mass == 60.0 and plant.params.gravity == pytest.approx(9.7)
    builtin = Plant(params, beta=-0.2)
    for k in range(100):
        effort = holding(builtin.beta, builtin.omega, k)
        plant.step((0.0, effort), 0.01, 4)
        builtin.step(effort, 0.01, 4)
    truth = plant.truth((0.0, effort))
    assert truth.planar().beta == pytest.approx(builtin.beta, abs=1e-9)
    roll, pitch, _, _ = joint_state(plant)
    for got, want in zip(plant.readings(),
                         expected_readings(truth, roll, pitch, geometry, 0.3, 9.7)):
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_a_model_without_the_sites_is_refused(tmp_path):
    path = tmp_path / 'bad.xml'
    path.write_text(open(default_model_file()).read().replace('vdi_left', 'elsewhere'))
    with pytest.raises(ValueError, match='vdi_left'):
        MujocoPlant(str(path))


def test_the_body_falls_and_then_lies_at_rest():
    plant = MujocoPlant(roll=0.3, pitch=0.5)
    for k in range(300):
        plant.step((0.0, 0.0), 0.01, 4)
        if plant.fallen:
            break
    assert plant.fallen
    truth = plant.truth((0.0, 0.0))
    assert truth.omega == (0.0, 0.0, 0.0) and truth.effort == (0.0, 0.0)
    # At rest: every accelerometer reads gravity, g, whatever the attitude.
    for reading in plant.readings()[:3]:
        assert np.linalg.norm(reading) == pytest.approx(G, abs=1e-9)
    t = plant.t
    plant.step((10.0, 10.0), 0.01)
    assert plant.t == pytest.approx(t + 0.01) and plant.fallen


def test_sum_profiles_and_planar_profiles_drive_the_base():
    def planar_only(t):
        return 1.0, 0.5

    plant = MujocoPlant(profile=Sum(SHIP, planar_only))
    truth = plant.truth()
    a = SHIP.three_axis(0.0)
    assert truth.base_acceleration == pytest.approx((a[0] + 1.0, a[1], a[2] + 0.5))


def test_bad_inputs_raise():
    plant = MujocoPlant()
    with pytest.raises(ValueError):
        plant.step((math.nan, 0.0), 0.01)
    with pytest.raises(ValueError):
        plant.step((0.0, 0.0), 0.0)
    with pytest.raises(ValueError):
        plant.step((0.0, 0.0), 0.01, 0)
    with pytest.raises(ValueError):
        plant.reset(pitch=2.0)


def test_two_axis_noise_is_the_datasheet_model():
    noise = TwoAxisSensorNoise(100.0, 1.57e-3, 2.62e-4, gyro_bias=(0.0, 0.01, 0.0), seed=3)
    samples = [noise.sample(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
               for _ in range(2000)]
    accel = np.array([np.concatenate((s.front, s.rear, s.left)) for s in samples])
    gyro = np.array([s.gyro for s in samples])
    # Sample std within 3 sqrt(1/(2N)) = 4.7 % of sigma = rho sqrt(f_s / 2).
    np.testing.assert_allclose(accel.std(axis=0), 1.57e-3 * math.sqrt(50), rtol=0.047)
    np.testing.assert_allclose(gyro.std(axis=0), 2.62e-4 * math.sqrt(50), rtol=0.047)
    assert gyro[:, 1].mean() == pytest.approx(0.01, abs=4 * 2.62e-4 * math.sqrt(50 / 2000))
    assert samples[0].accel_variance == pytest.approx((1.57e-3 * math.sqrt(50)) ** 2)
