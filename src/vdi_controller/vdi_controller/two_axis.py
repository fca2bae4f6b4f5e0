"""
Two-axis balance: the adaptive torque law of vdi-model.md section 5 on roll and on pitch.

For a body on a universal joint (pitch hinge outer, roll hinge inner) with the torque
τ = (T_x, T_y) about x_b, y_b and a steady DEA u = (−sin p, sin r cos p, cos r cos p) in vdi_body,
the effective gravity −m g̃ u at the centre of mass gives the body torque
m r_C g̃ (sin r cos p, sin p, 0). Lagrange's equations in (r, p), with ω_b = (ṙ, cos r ṗ,
−sin r ṗ) and I_O about x_b, y_b, I_z about z_b, are

    I_O r̈ + (I_O − I_z) sin r cos r ṗ²         = m r_C g̃ cos p sin r − K_d ṙ + T_x
    (I_O cos² r + I_z sin² r) p̈ + (velocity terms) = cos r (m r_C g̃ sin p + T_y) − K_d ṗ

so near upright each axis is the planar plant I_O θ̈ = m r_C g̃ sin θ − K_d θ̇ + T: roll with the
gravity g̃ cos p, pitch with g̃ (after dividing by cos r). Each axis runs the law of section 5 on
(angle, rate, that gravity); the terms left out are products of rates and second order in the
angles, which the adaptation and the k r term absorb.

Shared parameters (the default): both axes have the same Θ = [K_d, m r_C, I_O] when the body is
axially symmetric and both hinges have the same damping (the default plant), so one estimate Θ̂
is adapted by both: with V = ½ I_O (r_x² + r_y²) + ½ (e_x² + e_y²) + ½ Θ̃ᵀ Γ⁻¹ Θ̃ and
Θ̂̇ = Γ (Y_xᵀ r_x + Y_yᵀ r_y), V̇ = Σ (−k r_i² − α e_i² + e_i r_i) ≤ 0 exactly as in one axis.
It matters because the adaptation rate scales with the angle (Y ∝ sin θ): alone, an axis that
starts at 6° learns m r_C more slowly than one at 8° and settles last; shared, it uses what the
other learned (from roll 6°, pitch 8°, 100 Hz, datasheet noise: into the 0.5° cone in 1.4–1.5 s
against 2.2–2.4 s per axis). The step is sequential within a sample (roll, then pitch from the
roll-updated Θ̂). shared_parameters=False keeps two independent estimates (an asymmetric body).

A fall of either axis stops both: the other axis then reports FALLEN with zero effort too, for
as long as the fallen one stays latched (until reset).
"""

from dataclasses import dataclass, replace
import math

from vdi_controller.adaptive import STATUS_ACTIVE, STATUS_FALLEN, STATUS_HOLD
from vdi_controller.adaptive import TorqueController

MSG_OTHER_AXIS_FALLEN = 'the other axis is beyond max_inclination'


@dataclass(frozen=True)
class AxisInput:
    """What a TorqueController reads of an estimate: one axis of a TwoAxisEstimate."""

    status: int
    theta: float
    theta_dot: float
    g_tilde: float
    theta_variance: float   # what the settled gain set's noise gate reads


@dataclass(frozen=True)
class TwoAxisControl:
    """The answer to one sample: each axis's ControlOutput; effort = (roll, pitch) in N m."""

    roll: object
    pitch: object

    @property
    def effort(self):
        """Return the (roll, pitch) torques about x_b, y_b to hold, N m."""
        return self.roll.effort, self.pitch.effort

    @property
    def fallen(self):
        """Return True when either axis has latched FALLEN."""
        return self.roll.fallen or self.pitch.fallen

    @property
    def status(self):
        """Return the status of the pair: FALLEN, else HOLD if an axis holds, else the axes'."""
        statuses = {self.roll.status, self.pitch.status}
        for status in (STATUS_FALLEN, STATUS_HOLD):
            if status in statuses:
                return status
        return statuses.pop() if len(statuses) == 1 else STATUS_ACTIVE

    @property
    def message(self):
        """Return the axes' messages, each named by its axis ('' when both are empty)."""
        return '; '.join(f'{name}: {out.message}' for name, out in
                         (('roll', self.roll), ('pitch', self.pitch)) if out.message)

    @property
    def saturated(self):
        """Return True when either axis's effort was limited."""
        return self.roll.saturated or self.pitch.saturated


class TwoAxisTorqueController:
    """The adaptive torque law per axis, Θ̂ shared by default (module docstring)."""

    def __init__(self, shared_parameters=True, **torque_arguments):
        """Make one TorqueController per axis with the same arguments (e.g. PRESETS['torque'])."""
        self.shared_parameters = bool(shared_parameters)
        self._roll = TorqueController(**torque_arguments)
        self._pitch = TorqueController(**torque_arguments)

    @property
    def axes(self):
        """Return the (roll, pitch) TorqueControllers."""
        return self._roll, self._pitch

    def reset(self):
        """Reset both axes: theta_hat_initial, FALLEN cleared."""
        self._roll.reset()
        self._pitch.reset()

    def update(self, t, estimate):
        """Answer a TwoAxisEstimate (or None) of sample time t with a TwoAxisControl."""
        if estimate is None:
            roll = pitch = None
        else:
            roll = AxisInput(estimate.status, estimate.roll, estimate.roll_rate,
                             estimate.g_tilde * math.cos(estimate.pitch), estimate.covariance[0])
            pitch = AxisInput(estimate.status, estimate.pitch, estimate.pitch_rate,
                              estimate.g_tilde, estimate.covariance[3])
        roll_out = self._roll.update(t, roll)
        if self.shared_parameters:
            # TorqueController has no public setter for theta_hat: the two share it here.
            self._pitch._theta_hat = self._roll._theta_hat.copy()
        pitch_out = self._pitch.update(t, pitch)
        if self.shared_parameters:
            self._roll._theta_hat = self._pitch._theta_hat.copy()
        outputs = [roll_out, pitch_out]
        if any(out.fallen for out in outputs):
            outputs = [out if out.fallen else replace(
                out, effort=0.0, effort_unsaturated=0.0, saturated=False, status=STATUS_FALLEN,
                message=MSG_OTHER_AXIS_FALLEN) for out in outputs]
        return TwoAxisControl(*outputs)
