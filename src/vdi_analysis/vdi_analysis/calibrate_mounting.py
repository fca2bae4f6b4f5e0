"""
calibrate_mounting: each IMU's rotation in vdi_body from a recorded session, as a parameter file.

usage: calibrate_mounting BAG -o mounting.yaml [--gyro-in front|rear] [--params-file FILE ...]

The session: the body held upright at rest for a few seconds, then pitched back and forth
(vdi_estimator.mounting_calibration says what it needs and refuses). The bag's raw imu/front,
imu/rear and gyro readings (sensor frames, as `record` or `ros2 bag record` stores them) are
paired by header stamp. The output sets front_rotation, rear_rotation, gyro_rotation and
gyro_bias for /**/vdi_estimator; load it after config/vdi.yaml. The geometry and gravity come
from the estimator's parameters (defaults, then --params-file).
"""

import argparse
from pathlib import Path
import sys

import numpy as np
from vdi_analysis.bag import read_messages
from vdi_analysis.parameter_files import node_parameters
from vdi_common.schema import ParameterError
from vdi_estimator.mounting_calibration import calibrate_mounting, MountingCalibrationError
from vdi_estimator.parameters import ESTIMATOR_SCHEMA
import yaml

TOPICS = {'front': 'imu/front', 'rear': 'imu/rear', 'gyro': 'gyro'}


def session_arrays(bag, namespace='/vdi'):
    """Return t (s) and {front, rear, gyro: (N, 3)} of the sets whose stamps all three share."""
    topics = {f'{namespace.rstrip("/")}/{name}': source for source, name in TOPICS.items()}
    by_stamp = {source: {} for source in TOPICS}
    for topic, _, _, msg in read_messages(bag, set(topics)):
        source = topics[topic]
        vector = msg.angular_velocity if source == 'gyro' else msg.linear_acceleration
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        by_stamp[source][stamp] = (vector.x, vector.y, vector.z)
    missing = [topic for topic, source in topics.items() if not by_stamp[source]]
    if missing:
        raise MountingCalibrationError(f'no readings on {", ".join(missing)} in {bag}')
    stamps = sorted(set.intersection(*(set(v) for v in by_stamp.values())))
    t = np.array(stamps, dtype=float) * 1e-9
    return t, {source: np.array([by_stamp[source][s] for s in stamps]) for source in TOPICS}


def parameter_file(calibration):
    """Return the YAML text of the estimator's parameter file with the calibration."""
    values = {
        'front_rotation': [float(v) for v in calibration.front_rotation],
        'rear_rotation': [float(v) for v in calibration.rear_rotation],
        'gyro_rotation': [float(v) for v in calibration.gyro_rotation],
        'gyro_bias': float(calibration.pitch_rate_bias),
    }
    header = (f'# calibrate_mounting: {calibration.rest_samples} sets at rest, pitching '
              f'{np.degrees(calibration.pitch_rms):.2f} deg RMS. Load after config/vdi.yaml.\n'
              '# The sim, if any, must be given the same rotations (they live in /** there).\n')
    return header + yaml.safe_dump({'/**/vdi_estimator': {'ros__parameters': values}},
                                   sort_keys=False)


def parse_arguments(argv):
    """Return the options of the command line."""
    parser = argparse.ArgumentParser(
        prog='calibrate_mounting', description='Estimate each IMU rotation in vdi_body from a '
        'recorded session (upright at rest, then pitched back and forth) and write a parameter '
        'file for the estimator.')
    parser.add_argument('bag', type=Path, metavar='BAG', help='bag directory of the session')
    parser.add_argument('-o', '--output', type=Path, required=True, metavar='FILE',
                        help='parameter file to write (YAML)')
    parser.add_argument('--gyro-in', choices=('front', 'rear'),
                        help="the gyro is that accelerometer's IMU: it shares its rotation")
    parser.add_argument('--params-file', dest='params_files', action='append', default=[],
                        type=Path, metavar='FILE',
                        help='ROS 2 parameter file for the geometry (repeatable, in order)')
    parser.add_argument('--namespace', default='/vdi', metavar='NS',
                        help='namespace of the sensor topics (default /vdi)')
    return parser.parse_args(argv)


def main(argv=None):
    """Calibrate; return the exit code (2 for an unusable session or bad parameters)."""
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    try:
        node = f"/{options.namespace.strip('/')}/vdi_estimator".replace('//', '/')
        values = ESTIMATOR_SCHEMA.resolve(node_parameters(options.params_files, node))
        t, readings = session_arrays(options.bag, options.namespace)
        calibration = calibrate_mounting(
            t, readings['front'], readings['rear'], readings['gyro'],
            geometry=(values['sensor_distance'], values['sensor_baseline']),
            gravity=values['gravity'], gyro_in=options.gyro_in)
    except (MountingCalibrationError, ParameterError, OSError, yaml.YAMLError) as error:
        print(f'calibrate_mounting: {error}', file=sys.stderr)
        return 2
    options.output.write_text(parameter_file(calibration))
    for name in ('front_rotation', 'rear_rotation', 'gyro_rotation'):
        degrees = ', '.join(f'{v:+.3f}' for v in np.degrees(getattr(calibration, name)))
        print(f'{name}: [{degrees}] deg')
    print(f'wrote {options.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
