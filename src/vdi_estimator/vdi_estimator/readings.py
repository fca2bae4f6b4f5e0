"""
From an Imu's fields to the estimator's inputs, and from a synchronized set to an estimate.

What the estimator node does with each reading, without ROS, so that the node and the offline
tools (vdi_analysis reprocess) do exactly the same. `accel_input` and `gyro_input` take the 37
float64 fields of an Imu (`imu_wire.read_imu`) and the sensor's mounting: the reading rotated
into vdi_body (a non-finite value reaches the estimator, which publishes INVALID), the rotated
covariance diagonal, replaced by the default on each axis when it is marked unknown (REP-145),
and the flags the node counts and warns about. Their data is what
the node pushes into the synchronizer; `estimate_set` runs the estimator on the set it completes,
`check_mounting` the mounting monitor (whose failed checks `mounting_check.mounting_status` adds
to the estimate's status).
`RestartDetector` is the node's rule for time jumping back (a restarted simulator, a looped bag).
"""

import math

import numpy as np

from vdi_common.mounting import Mounting
from vdi_estimator.imu_wire import ANGULAR_VELOCITY, ANGULAR_VELOCITY_COVARIANCE
from vdi_estimator.imu_wire import LINEAR_ACCELERATION, LINEAR_ACCELERATION_COVARIANCE
from vdi_estimator.imu_wire import unknown_covariance

FLAG_REASONS = ('nonfinite_value', 'bad_covariance', 'unknown_covariance')
IDENTITY = Mounting()


def accel_input(values, default_variance, mounting=IDENTITY):
    """
    Return ((reading, variance diagonal) in vdi_body, flags) of an accelerometer's Imu fields.

    flags: (reason, detail) of each FLAG_REASONS that applies. The reading and its covariance
    are rotated into vdi_body by mounting (a vdi_common.mounting.Mounting); a default variance
    is the same on every axis, so it needs no rotation.
    """
    flags = []
    reading = values[LINEAR_ACCELERATION:LINEAR_ACCELERATION + 3]
    x, y, z = reading
    if not math.isfinite(x + y + z):
        flags.append(('nonfinite_value', f'non-finite acceleration {reading}'))
    variance = values[LINEAR_ACCELERATION_COVARIANCE:LINEAR_ACCELERATION_COVARIANCE + 9:4]
    vx, vy, vz = variance
    if unknown_covariance(variance):
        flags.append(('unknown_covariance', 'covariance unknown'))
        variance = (default_variance,) * 3
    elif not (vx >= 0.0 and vy >= 0.0 and vz >= 0.0 and math.isfinite(vx + vy + vz)):
        flags.append(('bad_covariance', f'invalid covariance diagonal {variance}'))
    elif not mounting.identity:
        variance = mounting.covariance_to_body(values[
            LINEAR_ACCELERATION_COVARIANCE:LINEAR_ACCELERATION_COVARIANCE + 9])[0::4]
    if not mounting.identity:
        reading = mounting.to_body(reading)
    return (reading, variance), flags


def gyro_input(values, default_variance, mounting=IDENTITY):
    """
    Return ((pitch rate, its variance, (body rates, their variances)), flags) of a gyro's Imu.

    The rates are rotated into vdi_body by mounting; the pitch rate is the y component. The
    estimators take the first two; the mounting check all three rates. flags as accel_input's.
    """
    flags = []
    rates = values[ANGULAR_VELOCITY:ANGULAR_VELOCITY + 3]
    covariance = values[ANGULAR_VELOCITY_COVARIANCE:ANGULAR_VELOCITY_COVARIANCE + 9]
    diagonal = covariance[0::4]
    known = not unknown_covariance(diagonal)
    if not mounting.identity:
        rates = mounting.to_body(rates)
        if known and min(diagonal) >= 0.0 and math.isfinite(sum(diagonal)):
            diagonal = mounting.covariance_to_body(covariance)[0::4]
    rate = rates[1]
    if not math.isfinite(rate):
        flags.append(('nonfinite_value', f'non-finite pitch rate {rate}'))
    variance = diagonal[1]
    if not known:
        flags.append(('unknown_covariance', 'covariance unknown'))
        variance = default_variance
        diagonal = (variance,) * 3
    elif not (variance >= 0.0 and math.isfinite(variance)):
        flags.append(('bad_covariance', f'invalid pitch rate variance {variance}'))
    return (rate, variance, (rates, diagonal)), flags


def estimate_set(estimator, sample_set, applied_effort=None):
    """
    Return the estimator's Estimate of a sync.SampleSet.

    Each source's data in the set is (stamp, input) with input as accel_input / gyro_input
    give it; a set without a valid gyro passes no rate. applied_effort: see the estimators.
    """
    front, front_variance = sample_set.front[1]
    rear, rear_variance = sample_set.rear[1]
    if sample_set.gyro_valid:
        rate, rate_variance = sample_set.gyro[1][:2]
    else:
        rate = rate_variance = None
    # Equal variances everywhere (the usual case) take the estimator's scalar fast path.
    if front_variance == rear_variance and front_variance.count(front_variance[0]) == 3:
        accel_variance = front_variance[0]
    else:
        accel_variance = (front_variance, rear_variance)
    return estimator.update(sample_set.stamp, front, rear, rate, accel_variance, rate_variance,
                            sample_set.gyro_valid, applied_effort)


def check_mounting(monitor, sample_set):
    """Add a sync.SampleSet to a mounting_check.MountingMonitor; return the checks that fail."""
    front, front_variance = sample_set.front[1]
    rear, rear_variance = sample_set.rear[1]
    return monitor.update(sample_set.stamp, front, rear, front_variance, rear_variance,
                          sample_set.gyro[1][2] if sample_set.gyro_valid else None)


class RestartDetector:
    """Tell when both accelerometers jumped back by more than max_future s: start afresh."""

    def __init__(self, max_future):
        """Start with no stamps seen."""
        self.max_future = max_future
        self.restarts = 0
        self._newest = {}
        self._jumped_back = set()

    def jumped_back(self, source, t):
        """Take a sample stamp (s) of source; return True when the caller must restart."""
        newest = self._newest.get(source, -math.inf)
        if t >= newest - self.max_future:
            if t > newest:
                self._newest[source] = t
            if self._jumped_back:
                self._jumped_back.discard(source)
            return False
        self._jumped_back.add(source)
        if source == 'gyro' or not {'front', 'rear'} <= self._jumped_back:
            return False
        self._newest = {source: t}
        self._jumped_back.clear()
        self.restarts += 1
        return True


def estimate_sets(estimator, sample_sets, applied_effort=None):
    """
    Return the estimator's batch results (dict of arrays keyed like Estimate) of SampleSets.

    applied_effort: None or one effort per set (see the estimators).

    The batch counterpart of estimate_set for offline use: the estimators' batch gives the
    results of one update per set, in order, with the state carried over.
    """
    count = len(sample_sets)
    # Lists first, one array each: assigning rows of arrays costs a microsecond apiece.
    front = [sample_set.front[1] for sample_set in sample_sets]
    rear = [sample_set.rear[1] for sample_set in sample_sets]
    unknown = (math.nan, math.nan)
    rates = np.array([sample_set.gyro[1][:2] if sample_set.gyro_valid else unknown
                      for sample_set in sample_sets], dtype=float).reshape(count, 2)
    return estimator.batch(
        np.array([sample_set.stamp for sample_set in sample_sets], dtype=float),
        np.array([reading for reading, _ in front], dtype=float).reshape(count, 3),
        np.array([reading for reading, _ in rear], dtype=float).reshape(count, 3),
        rates[:, 0],
        np.array([(f, r) for (_, f), (_, r) in zip(front, rear)], dtype=float).reshape(
            count, 2, 3),
        rates[:, 1], np.array([sample_set.gyro_valid for sample_set in sample_sets], dtype=bool),
        applied_effort)


def estimate_two_axis_set(estimator, sample_set, left, accel_bias=((0.0,) * 3, (0.0,) * 3)):
    """
    Return the two_axis.TwoAxisClosedForm estimate of a sync.SampleSet and its LEFT input.

    left: the (reading, variance) accel_input gives for imu/left, or None (the estimator then
    takes the roll acceleration from the gyro, DEGRADED). accel_bias: the [x, y, z] biases of
    front and rear in vdi_body, subtracted as the planar estimators do. A set without a valid
    gyro has no body rates: INVALID, the two-axis form needs all three.
    """
    front, front_variance = sample_set.front[1]
    rear, rear_variance = sample_set.rear[1]
    front = [f - b for f, b in zip(front, accel_bias[0])]
    rear = [r - b for r, b in zip(rear, accel_bias[1])]
    if sample_set.gyro_valid:
        rates, rate_variances = sample_set.gyro[1][2]
    else:
        rates = rate_variances = (math.nan,) * 3
    reading, left_variance = (None, front_variance) if left is None else left
    return estimator.update(sample_set.stamp, front, rear, reading, rates,
                            (front_variance, rear_variance, left_variance), rate_variances)
