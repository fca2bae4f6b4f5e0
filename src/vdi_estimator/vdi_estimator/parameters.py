"""
The vdi_estimator node's parameters and what they build (ROS-free).

`ESTIMATOR_SCHEMA` is the one list of the estimator's parameters: the node declares it, and the
harness twin of a ROS run and the offline tools resolve parameter files against it. The
builders turn resolved values into the estimator and the synchronizer, the same for all.
"""


from vdi_common.actuation import ACTUATIONS
from vdi_common.mounting import mounting_parameters
from vdi_common.schema import Parameter, Schema, SHARED_PARAMETERS
from vdi_estimator import ESTIMATOR_MODES, make_estimator
from vdi_estimator.closed_form import CENTRIPETAL_SOURCES
from vdi_estimator.left_sync import LeftMatcher
from vdi_estimator.sync import StampSynchronizer
from vdi_estimator.two_axis import TwoAxisClosedForm

# The parameters each built object depends on: a change of one of them rebuilds it.
ESTIMATOR_KEYS = ('sensor_distance', 'sensor_baseline', 'gravity', 'mode', 'centripetal_source',
                  'min_g_tilde', 'gyro_bias', 'accel_bias_front', 'accel_bias_rear',
                  'actuation')
# The estimator's `actuation` values: an actuation of vdi_common.actuation, or none.
NO_ACTUATION = 'none'
SYNC_KEYS = ('sync_tolerance', 'gyro_timeout', 'max_future')
TWO_AXIS_KEYS = ('sensor_distance', 'sensor_baseline', 'left_offset', 'min_g_tilde', 'gyro_bias')


def estimator_arguments(values):
    """Return (mode, keyword arguments of make_estimator) of resolved estimator values."""
    return values['mode'], {
        'geometry': (values['sensor_distance'], values['sensor_baseline']),
        'gravity': values['gravity'], 'centripetal_source': values['centripetal_source'],
        'min_g_tilde': values['min_g_tilde'], 'gyro_bias': values['gyro_bias'],
        'accel_bias': (values['accel_bias_front'], values['accel_bias_rear']),
        'actuation': None if values['actuation'] == NO_ACTUATION else values['actuation']}


def build_estimator(values):
    """Return the estimator the values describe (ValueError, ImportError if none)."""
    mode, arguments = estimator_arguments(values)
    return make_estimator(mode, **arguments)


def build_synchronizer(values):
    """Return the stamp synchronizer the values describe."""
    return StampSynchronizer(values['sync_tolerance'], values['gyro_timeout'],
                             future_tolerance=values['max_future'])


def build_two_axis_estimator(values):
    """Return the two-axis closed form (vdi-model.md section 9) the values describe."""
    return TwoAxisClosedForm((values['sensor_distance'], values['sensor_baseline']),
                             values['left_offset'], values['min_g_tilde'],
                             (0.0, values['gyro_bias'], 0.0))


def build_left_matcher(values):
    """Return the matcher of imu/left to the synchronized sets (the gyro's tolerances)."""
    return LeftMatcher(values['sync_tolerance'], values['gyro_timeout'])


def check_estimator_parameters(values):
    """Return why the estimator cannot run with these values, or None."""
    try:
        build_estimator(values)
        build_synchronizer(values)
        build_two_axis_estimator(values)
    except ImportError as error:
        return f"parameter 'mode': '{values['mode']}' is not available ({error})"
    except ValueError as error:
        return str(error)
    return None


_MOUNTING_ROWS = mounting_parameters(read_only=False)
ESTIMATOR_SCHEMA = Schema([
    *SHARED_PARAMETERS,
    *_MOUNTING_ROWS,
    Parameter('axes', 1, '1: inclination only; 2: also two_axis_inclination (roll and pitch, '
              'vdi-model.md section 9) from imu/left besides front, rear and a 3-axis gyro',
              low=1, high=2, read_only=True),
    Parameter('mode', 'fused', 'estimator: fused (closed-form immunity, gyro quietness) or the '
              "paper's closed form",
              choices=ESTIMATOR_MODES),
    Parameter('centripetal_source', 'accelerometers',
              'where the centripetal term l omega^2 of g_tilde cos(theta) comes from',
              choices=CENTRIPETAL_SOURCES),
    Parameter('actuation', 'torque',
              'what the commands on effort are: the fused estimator models their steps '
              '(none: it ignores them; commands of another mode are rejected)',
              choices=(NO_ACTUATION, *ACTUATIONS)),
    Parameter('effort_wait', 0.0,
              's of wall time a set waits for the command answering the previous set, so that '
              'it is estimated with the effort the plant got: for lockstep loops and replays, '
              'where the plant waits too (0: never waits, for real time, where a wait only adds '
              'latency); after a wait that times out, sets do not wait until a command answers '
              'the latest set',
              low=0.0, high=10.0),
    Parameter('sync_tolerance', 0.0004, 's: front/rear/gyro stamps that belong to one sample',
              low=1e-9, high=1.0),
    Parameter('gyro_timeout', 0.1, 's of sample time without a gyro sample: gyro stale, DEGRADED',
              low=1e-3, high=60.0),
    Parameter('min_g_tilde', 2.0, 'm/s^2: below, free fall, INVALID', low=1e-3, high=100.0),
    Parameter('calibration_duration', 2.0, 's of samples averaged by the calibration services',
              low=0.01, high=600.0),
    Parameter('max_future', 1.0,
              's: a stamp further ahead of the node clock, or of the other inputs, is rejected; '
              'a jump back further on both accelerometers restarts the synchronizer',
              low=1e-3, high=3600.0),
    Parameter('gyro_bias', 0.0, 'rad/s, subtracted from the pitch rate (calibrate_gyro)',
              low=-1.0, high=1.0),
    Parameter('accel_bias_front', [0.0, 0.0, 0.0],
              'm/s^2 [x, y, z] in vdi_body, subtracted from imu/front once rotated '
              '(calibrate_accelerometers)',
              low=-5.0, high=5.0, length=3),
    Parameter('accel_bias_rear', [0.0, 0.0, 0.0],
              'm/s^2 [x, y, z] in vdi_body, subtracted from imu/rear once rotated '
              '(calibrate_accelerometers)',
              low=-5.0, high=5.0, length=3),
    Parameter('accel_noise_variance', 1.23e-4,
              '(m/s^2)^2 per axis, used when a message gives no covariance (ADXL213 at 100 Hz)',
              low=0.0, high=1e3),
    Parameter('gyro_noise_variance', 3.43e-6,
              '(rad/s)^2, used when a message gives no covariance (ADXRS450 at 100 Hz)',
              low=0.0, high=1e3),
    Parameter('rest_gyro_tolerance', 0.005,
              'rad/s: gyro std allowed above its noise while calibrating at rest',
              low=0.0, high=10.0),
    Parameter('rest_accel_tolerance', 0.05,
              'm/s^2: accelerometer std allowed above its noise while calibrating at rest',
              low=0.0, high=100.0),
    Parameter('front_frame_id', 'vdi_front', 'frame_id expected on imu/front'),
    Parameter('rear_frame_id', 'vdi_rear', 'frame_id expected on imu/rear'),
    Parameter('gyro_frame_id', 'vdi_gyro', 'frame_id expected on gyro'),
    Parameter('left_frame_id', 'vdi_left', 'frame_id expected on imu/left (axes 2)'),
    Parameter('body_frame_id', 'vdi_body', 'frame_id of the inclination'),
    Parameter('queue_depth', 1000,
              'depth of the input subscriptions and the inclination publisher (bursts, stalls)',
              low=1, high=100000, read_only=True),
], check_estimator_parameters)
