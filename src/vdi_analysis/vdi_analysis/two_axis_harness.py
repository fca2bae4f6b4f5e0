"""
Two-axis closed loop without ROS: MuJoCo plant, datasheet noise, two-axis closed form, control.

The sampling convention of harness.py: sample k at t_k = k / rate_hz reads the state at t_k with
the effort of the previous answer acting; the answer is held over [t_k, t_k+1) in `substeps`
RK4 steps. Needs the `mujoco` package (the plant imports it).
"""

from dataclasses import dataclass
import math

import numpy as np

from vdi_controller.presets import PRESETS
from vdi_controller.two_axis import TwoAxisTorqueController
from vdi_estimator.two_axis import TwoAxisClosedForm
from vdi_sim.mujoco_plant import MujocoPlant
from vdi_sim.sensors import DEFAULT_ACCEL_NOISE_DENSITY, DEFAULT_GYRO_NOISE_DENSITY
from vdi_sim.sensors import TwoAxisSensorNoise

CONE = math.radians(0.5)


@dataclass(frozen=True)
class TwoAxisRun:
    """Per sample: truth tilt (angle of z_b from the DEA), roll, pitch, estimates, effort."""

    t: np.ndarray
    tilt: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    roll_estimate: np.ndarray
    pitch_estimate: np.ndarray
    effort: np.ndarray  # (N, 2): roll, pitch torques, N m
    fell: bool

    def settling_time(self, cone=CONE):
        """Return the first time from which the tilt stays inside the cone to the end, or inf."""
        outside = np.nonzero(self.tilt >= cone)[0]
        if self.fell or (outside.size and outside[-1] == self.t.size - 1):
            return math.inf
        return float(self.t[outside[-1] + 1]) if outside.size else float(self.t[0])


def run_two_axis(roll=math.radians(6.0), pitch=math.radians(8.0), duration=10.0, rate_hz=100.0,
                 substeps=4, profile=None, seed=0, noise=True, left=True, model_file=None,
                 controller_arguments=None, rate_window=None):
    """
    Run the loop from the hinge angles (roll, pitch) at rest; return a TwoAxisRun.

    profile: base acceleration (vdi_sim.profiles; None: still base); noise: datasheet noise on
    every axis (else none); left: False runs the estimator without LEFT (gyro-slope fallback);
    controller_arguments: TorqueController keywords for both axes (default PRESETS['torque']);
    rate_window: the estimator's gyro-slope window (None: its default).
    """
    plant = MujocoPlant(model_file, profile, roll=roll, pitch=pitch)
    geometry, left_offset = plant.geometry
    scale = 1.0 if noise else 0.0
    sensors = TwoAxisSensorNoise(rate_hz, scale * DEFAULT_ACCEL_NOISE_DENSITY,
                                 scale * DEFAULT_GYRO_NOISE_DENSITY, seed=seed)
    estimator = TwoAxisClosedForm(geometry, left_offset=left_offset, **(
        {} if rate_window is None else {'rate_window': rate_window}))
    controller = TwoAxisTorqueController(
        **(PRESETS['torque'] if controller_arguments is None else controller_arguments))
    dt = 1.0 / rate_hz
    rows = []
    effort = (0.0, 0.0)
    fell = False
    for k in range(int(round(duration * rate_hz)) + 1):
        t = k * dt
        truth = plant.truth(effort)
        r = sensors.sample(*plant.readings())
        estimate = estimator.update(t, r.front, r.rear, r.left if left else None, r.gyro,
                                    r.accel_variance, r.gyro_variance)
        output = controller.update(t, estimate)
        rows.append((t, math.acos(min(1.0, truth.dea[2])), truth.roll, truth.pitch,
                     estimate.roll, estimate.pitch, *output.effort))
        if truth.fallen or output.fallen:
            fell = True
            break
        effort = output.effort
        plant.step(effort, dt, substeps)
    table = np.array(rows)
    return TwoAxisRun(*table[:, :6].T, effort=table[:, 6:], fell=fell)
