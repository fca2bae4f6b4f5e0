"""The vdi_sim node with backend mujoco: readings, truths, two-axis effort, planar equivalence."""

import math
import pathlib
import re
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from sim_probe import (make_sim, Probe, pure_run, RELIABLE_DEEP, spin_until, stamp_ns,
                       truth_values, vector)
from vdi_common.mounting import Mounting
from vdi_common.schema import ParameterError
from vdi_msgs.msg import TwoAxisEffort, TwoAxisInclination
from vdi_msgs.srv import ResetSim
from vdi_sim.mujoco_plant import default_model_file, MujocoPlant
from vdi_sim.parameters import build_plant, SIM_SCHEMA
from vdi_sim.plant import PlantParams
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import Geometry, TwoAxisSensorNoise

SHIP = {'base_profile': 'sine', 'base_amplitude': 1.5, 'base_period': 5.0,
        'heave_amplitude': 1.0, 'heave_period': 4.0, 'sway_amplitude': 1.0, 'sway_period': 7.0}
ROTATIONS = {'front_rotation': [0.0, 0.0, math.pi], 'rear_rotation': [0.1, -0.2, 0.3],
             'left_rotation': [-0.4, 0.2, 1.0], 'gyro_rotation': [0.0, math.pi / 2, 0.0]}
TWO_AXIS_TOPICS = ('imu/front', 'imu/rear', 'imu/left', 'gyro', 'truth', '/diagnostics')
TWO_AXIS_TRUTH = ('roll', 'pitch', 'roll_rate', 'pitch_rate', 'g_tilde')


def holding(roll, pitch, roll_rate, pitch_rate, k):
    """Return a (roll, pitch) PD torque that keeps the body up (m r_C g = 1042 N m/rad)."""
    return (-1500.0 * roll - 400.0 * roll_rate + 50.0 * math.sin(0.1 * k),
            -1500.0 * pitch - 400.0 * pitch_rate)


class TwoAxisProbe(Probe):
    """A Probe that also records two_axis_truth and answers it on two_axis_effort."""

    def __init__(self, context, namespace, respond_two_axis=None, **kwargs):
        super().__init__(context, namespace, **kwargs)
        self.two_axis_truth = []
        self.respond_two_axis = respond_two_axis
        self.node.create_subscription(TwoAxisInclination, 'two_axis_truth', self._on_two_axis,
                                      RELIABLE_DEEP)
        self.two_axis_effort = self.node.create_publisher(TwoAxisEffort, 'two_axis_effort', 10)

    def _on_two_axis(self, msg):
        self.two_axis_truth.append(msg)
        if self.respond_two_axis is not None:
            roll, pitch = self.respond_two_axis(len(self.two_axis_truth) - 1, msg)
            answer = TwoAxisEffort(roll=roll, pitch=pitch)
            answer.header.stamp = msg.header.stamp
            self.two_axis_effort.publish(answer)


def pure_mujoco_run(samples, effort_of, values):
    """Return [(truth, readings)] of MujocoPlant and TwoAxisSensorNoise in the node's order."""
    profile = make_profile(values['base_profile'], values['base_amplitude'],
                           values['base_period'], values['heave_amplitude'],
                           values['heave_period'], sway_amplitude=values['sway_amplitude'],
                           sway_period=values['sway_period'])
    plant = MujocoPlant(profile=profile, params=PlantParams(fall_angle=values['fall_angle']),
                        geometry=Geometry(), left_offset=values['left_offset'],
                        roll=values['initial_roll'], pitch=values['initial_beta'])
    noise = TwoAxisSensorNoise(values['rate_hz'], gyro_bias=(0.0, values['gyro_bias'], 0.0),
                               seed=values['seed'],
                               rotations={sensor: values[f'{sensor}_rotation']
                                          for sensor in ('front', 'rear', 'left', 'gyro')})
    effort = (0.0, 0.0)
    run = []
    for k in range(samples):
        truth = plant.truth(effort)
        run.append((truth, noise.sample(*plant.readings())))
        effort = effort_of(k, truth)
        plant.step(effort, 1.0 / values['rate_hz'], values['substeps'])
    return run


def test_lockstep_3d_readings_and_truths_equal_the_pure_modules(executor, context, namespace):
    overrides = dict(SHIP, **ROTATIONS, backend='mujoco', seed=5, gyro_bias=0.01,
                     initial_roll=0.1, initial_beta=0.14, left_offset=0.3)
    values = SIM_SCHEMA.resolve(overrides)
    samples = 200

    def respond(k, truth):
        return holding(truth.roll, truth.pitch, truth.roll_rate, truth.pitch_rate, k)
    probe = TwoAxisProbe(context, namespace, respond_two_axis=respond, topics=TWO_AXIS_TOPICS)
    sim = make_sim(context, namespace, lockstep=True, real_time_factor=0.0, **overrides)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.two_axis_truth) >= samples, 60.0)

    def pure_response(k, truth):
        # The node's answer comes from the two_axis_truth message: the same values.
        return respond(k, truth)
    expected = pure_mujoco_run(samples, pure_response, values)
    by_stamp = {topic: {stamp_ns(msg): msg for msg in probe.messages[topic]}
                for topic in ('imu/front', 'imu/rear', 'imu/left', 'gyro', 'truth')}
    for k, (msg, (truth, readings)) in enumerate(zip(probe.two_axis_truth, expected)):
        stamp = stamp_ns(msg)
        assert stamp - stamp_ns(probe.two_axis_truth[0]) == k * 10_000_000
        assert msg.status == TwoAxisInclination.STATUS_OK and msg.header.frame_id == 'vdi_body'
        assert tuple(getattr(msg, name) for name in TWO_AXIS_TRUTH) == \
            tuple(getattr(truth, name) for name in TWO_AXIS_TRUTH), f'two-axis truth {k}'
        assert vector(msg.dea) == truth.dea
        assert truth_values(by_stamp['truth'][stamp]) == truth_values(truth.planar())
        for topic, reading in (('imu/front', readings.front), ('imu/rear', readings.rear),
                               ('imu/left', readings.left)):
            assert vector(by_stamp[topic][stamp].linear_acceleration) == tuple(reading), \
                f'{topic} of sample {k}'
        assert vector(by_stamp['gyro'][stamp].angular_velocity) == tuple(readings.gyro)
        assert by_stamp['imu/left'][stamp].header.frame_id == 'vdi_left'
    truths = [truth for truth, _ in expected]
    # The loop moved both axes and the base in 3-D, and the efforts reached the plant.
    assert np.ptp([t.roll for t in truths]) > 0.05 and np.ptp([t.pitch for t in truths]) > 0.05
    assert min(np.ptp([t.base_velocity[i] for t in truths]) for i in range(3)) > 0.1
    assert truths[-1].effort != (0.0, 0.0)
    # Rotated back, the readings are MuJoCo's specific force: LEFT minus the centre is, at
    # section 9's lever, ω̇ × w y_b + ω × (ω × w y_b) (independent of the noise only to its sigma).
    truth, readings = expected[100]
    left = Mounting(ROTATIONS['left_rotation']).matrix @ readings.left
    centre = Mounting(ROTATIONS['rear_rotation']).matrix @ readings.rear
    centre = 0.5 * (centre + Mounting(ROTATIONS['front_rotation']).matrix @ readings.front)
    omega, omega_dot, arm = np.array(truth.omega), np.array(truth.omega_dot), (0.0, 0.3, 0.0)
    lever = np.cross(omega_dot, arm) + np.cross(omega, np.cross(omega, arm))
    # 5 sigma of the difference of LEFT and the mean of two: sigma sqrt(3/2), sigma = 0.011.
    np.testing.assert_allclose(left - centre, lever, atol=5 * 0.011 * math.sqrt(1.5))


def torque_pd(k, truth):
    return -2000.0 * truth.beta - 500.0 * truth.omega


def test_planar_motion_reads_as_the_builtin_backend(executor, context, namespace):
    # Noise-free, roll 0, no sway: MuJoCo's sensors must give section 2's readings (1e-6).
    overrides = {'base_profile': 'sine', 'base_amplitude': 1.5, 'base_period': 1.0,
                 'heave_amplitude': 0.5, 'heave_period': 0.7, 'accel_noise_density': 0.0,
                 'gyro_noise_density': 0.0, 'initial_beta': 0.12, 'initial_omega': 0.05}
    samples = 150
    probe = TwoAxisProbe(context, namespace, respond=torque_pd, topics=TWO_AXIS_TOPICS)
    sim = make_sim(context, namespace, lockstep=True, real_time_factor=0.0, backend='mujoco',
                   **overrides)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.two_axis_truth) >= samples, 60.0)
    expected = pure_run(samples, torque_pd, **overrides)
    by_stamp = {topic: {stamp_ns(msg): msg for msg in probe.messages[topic]}
                for topic in ('imu/front', 'imu/rear', 'imu/left', 'gyro')}
    by_stamp['two_axis_truth'] = {stamp_ns(msg): msg for msg in probe.two_axis_truth}
    for k, (msg, (truth, readings)) in enumerate(zip(probe.truth, expected)):
        np.testing.assert_allclose(truth_values(msg)[:-1], truth_values(truth)[:-1], atol=1e-6,
                                   err_msg=f'truth of sample {k}')
        stamp = stamp_ns(msg)
        front = vector(by_stamp['imu/front'][stamp].linear_acceleration)
        rear = vector(by_stamp['imu/rear'][stamp].linear_acceleration)
        np.testing.assert_allclose(front, readings.front, atol=1e-6)
        np.testing.assert_allclose(rear, readings.rear, atol=1e-6)
        np.testing.assert_allclose(vector(by_stamp['gyro'][stamp].angular_velocity),
                                   readings.gyro, atol=1e-6)
        # In the pitch plane LEFT's lever terms vanish: it reads f_P, the mean of the two.
        np.testing.assert_allclose(vector(by_stamp['imu/left'][stamp].linear_acceleration),
                                   0.5 * (readings.front + readings.rear), atol=1e-6)
        two_axis = by_stamp['two_axis_truth'][stamp]
        assert two_axis.roll == pytest.approx(0.0, abs=1e-12)
        assert two_axis.pitch == pytest.approx(truth.theta, abs=1e-6)
    assert max(abs(truth.effort) for truth, _ in expected) > 10.0


def call(executor, client, request, timeout=10.0):
    future = client.call_async(request)
    assert spin_until(executor, future.done, timeout)
    return future.result()


def test_3d_fall_is_reported_and_reset_restarts_in_the_pitch_plane(
        executor, context, namespace, capfd):
    probe = Probe(context, namespace, topics=('truth', '/diagnostics'))
    client = probe.node.create_client(ResetSim, 'sim/reset')
    sim = make_sim(context, namespace, backend='mujoco', initial_roll=1.2, initial_beta=0.3)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: sum(msg.fallen for msg in probe.truth) >= 20, 30.0)
    fallen = [msg for msg in probe.truth if msg.fallen]
    # Lying still at fall_angle from vertical: cos(tilt) = cos(roll) cos(pitch) (the hinges).
    assert {(msg.beta, msg.omega) for msg in fallen} == {(fallen[0].beta, 0.0)}
    state = sim._plant.truth()
    tilt = math.acos(math.cos(state.gravity_roll) * math.cos(state.gravity_pitch))
    assert 1.5708 <= tilt < 1.5708 + 0.05 and state.gravity_pitch == fallen[0].beta

    def errored():
        report = probe.sim_status()
        return report is not None and report[0].level == DiagnosticStatus.ERROR
    assert spin_until(executor, errored, 10.0)
    # Upright and unforced, the body stays up: one fall only.
    assert call(executor, client, ResetSim.Request(beta=0.0, omega=0.0)).success
    after = len(probe.truth)

    def restarted():
        return any((msg.beta, msg.fallen, msg.base_velocity) == (0.0, False, 0.0)
                   for msg in probe.truth[after:])
    assert spin_until(executor, restarted, 10.0)
    state = sim._plant.truth()
    assert (state.gravity_roll, *state.omega) == pytest.approx((0.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert capfd.readouterr().err.count('the body fell') == 1


def test_bad_model_file_is_a_parameter_error(context, namespace, tmp_path):
    broken = tmp_path / 'no_left.xml'
    broken.write_text(pathlib.Path(default_model_file()).read_text().replace(
        'name="vdi_left"', 'name="elsewhere"').replace('site="vdi_left"', 'site="elsewhere"'))
    for model_file, words in ((str(tmp_path / 'missing.xml'), 'missing.xml'),
                              (str(broken), "lacks the sites ['vdi_left']")):
        with pytest.raises(ParameterError, match=re.escape(words)):
            make_sim(context, namespace, backend='mujoco', model_file=model_file)


def test_a_model_file_whose_sites_differ_from_the_geometry_is_warned_about(
        context, namespace, tmp_path, capfd):
    wider = tmp_path / 'wider.xml'
    wider.write_text(pathlib.Path(default_model_file()).read_text().replace(
        '<site name="vdi_left" pos="0 0.25 2"/>', '<site name="vdi_left" pos="0 0.3 2"/>'))
    sim = make_sim(context, namespace, backend='mujoco', model_file=str(wider))
    assert sim._plant.geometry[1] == 0.3
    log = capfd.readouterr().err
    assert 'its sites give left_offset = 0.3 m, the parameter is 0.25 m' in log
    assert 'sensor_distance' not in log and 'sensor_baseline' not in log
    sim.destroy_node()


def test_a_model_file_keeps_its_own_values():
    values = SIM_SCHEMA.resolve({'backend': 'mujoco', 'model_file': default_model_file(),
                                 'mass': 50.0, 'left_offset': 0.4, 'fall_angle': 1.0})
    plant = build_plant(values)
    assert plant.params.mass == 85.0 and plant.geometry[1] == 0.25
    assert plant.params.fall_angle == 1.0
    packaged = build_plant(dict(values, model_file=''))
    assert packaged.params.mass == 50.0 and packaged.geometry[1] == 0.4


@pytest.mark.parametrize('given,words', [
    ({'sway_amplitude': 0.5}, "'sway_amplitude': 0.5 needs backend mujoco"),
    ({'initial_roll': 0.1}, "'initial_roll': 0.1 needs backend mujoco"),
    ({'model_file': 'robot.xml'}, "'model_file': 'robot.xml' needs backend mujoco"),
    ({'backend': 'mujoco', 'actuation': 'acceleration'}, 'backend mujoco takes torques only'),
    ({'backend': 'bullet'}, "'bullet' is not one of builtin, mujoco"),
])
def test_sim_parameter_sets_that_cannot_run(given, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        SIM_SCHEMA.resolve(given)


def test_mujoco_is_imported_only_with_backend_mujoco():
    script = ('import sys; from vdi_sim.parameters import build_plant, build_sensors, '
              'SIM_SCHEMA; import vdi_sim.sim_node; v = SIM_SCHEMA.defaults(); '
              'build_plant(v); build_sensors(v); assert "mujoco" not in sys.modules; '
              'build_plant(dict(v, backend="mujoco")); assert "mujoco" in sys.modules')
    subprocess.run([sys.executable, '-c', script], check=True)
