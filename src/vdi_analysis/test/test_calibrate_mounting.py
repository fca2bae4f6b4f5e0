"""calibrate_mounting on a recorded (simulated) session: the rotations and the refusals."""

import math
from types import SimpleNamespace

import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
from vdi_analysis.bag import BagWriter
from vdi_analysis.calibrate_mounting import main
from vdi_common.mounting import rotation_angle, rotation_matrix
from vdi_sim.sensors import Geometry, SensorSimulator
import yaml

RATE = 100.0
ROTATIONS = {'front': [0.4, -1.1, 2.5], 'rear': [-0.3, 0.7, -2.9], 'gyro': [1.2, 0.2, -0.6]}
Y = np.array([0.0, 1.0, 0.0])


def record_session(path, pitching=True, duration=30.0, rest=8.0):
    """Write a bag of a body at rest for `rest` s, then pitched +-10 deg at 0.5 Hz (or not)."""
    sensors = SensorSimulator(Geometry(), 9.81, RATE, seed=7, rotations=ROTATIONS)
    w, amplitude = math.pi, math.radians(10.0) if pitching else 0.0
    with BagWriter(path) as bag:
        for topic in ('/vdi/imu/front', '/vdi/imu/rear', '/vdi/gyro'):
            bag.add_topic(topic, 'sensor_msgs/msg/Imu')
        for k in range(int(duration * RATE)):
            t = k / RATE
            tau = max(t - rest, 0.0)
            readings = sensors.sample(SimpleNamespace(
                beta=amplitude * math.sin(w * tau), omega=amplitude * w * math.cos(w * tau)
                if tau > 0.0 else 0.0, omega_dot=-amplitude * w * w * math.sin(w * tau),
                base_acceleration=0.0, base_vertical_acceleration=0.0))
            stamp_ns = 1_000_000_000 + k * 10_000_000
            for topic, name, field in (('/vdi/imu/front', 'front', 'linear_acceleration'),
                                       ('/vdi/imu/rear', 'rear', 'linear_acceleration'),
                                       ('/vdi/gyro', 'gyro', 'angular_velocity')):
                msg = Imu()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
                vector = getattr(msg, field)
                vector.x, vector.y, vector.z = getattr(readings, name).tolist()
                bag.write(topic, stamp_ns, serialize_message(msg))


def test_rotations_from_a_recorded_session(tmp_path, capsys):
    record_session(tmp_path / 'session')
    output = tmp_path / 'mounting.yaml'
    assert main([str(tmp_path / 'session'), '-o', str(output)]) == 0
    values = yaml.safe_load(output.read_text())['/**/vdi_estimator']['ros__parameters']
    for sensor in ('front', 'rear'):
        error = rotation_matrix(values[f'{sensor}_rotation']) @ rotation_matrix(
            ROTATIONS[sensor]).T
        assert math.degrees(rotation_angle(error)) < 0.2, sensor
    # A pitch-only session shows the gyro's axis (y_b), not its turn about it.
    axis = rotation_matrix(values['gyro_rotation']).T @ Y
    truth = rotation_matrix(ROTATIONS['gyro']).T @ Y
    assert math.degrees(math.acos(min(1.0, float(axis @ truth)))) < 0.2
    assert 'wrote' in capsys.readouterr().out


def test_a_session_without_pitching_is_refused_with_a_reason(tmp_path, capsys):
    record_session(tmp_path / 'still', pitching=False, duration=12.0)
    assert main([str(tmp_path / 'still'), '-o', str(tmp_path / 'mounting.yaml')]) == 2
    assert 'pitch' in capsys.readouterr().err
    assert not (tmp_path / 'mounting.yaml').exists()


def test_a_bag_without_the_sensor_topics_is_refused(tmp_path, capsys):
    with BagWriter(tmp_path / 'empty') as bag:
        bag.add_topic('/vdi/imu/front', 'sensor_msgs/msg/Imu')
    assert main([str(tmp_path / 'empty'), '-o', str(tmp_path / 'm.yaml')]) == 2
    assert 'no readings' in capsys.readouterr().err
