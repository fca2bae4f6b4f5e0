"""
The 3-D plant on MuJoCo (vdi-model.md section 9): a body on a universal joint on a moving base.

The model is an MJCF file, by default the packaged ``models/vdi_pendulum.xml`` (its comment
gives the plant and the joint order). What this module needs of a model, found by type and name:

- sites ``vdi_front``, ``vdi_rear``, ``vdi_left``, ``vdi_gyro`` on one body (vdi_body: its frame
  origin is the base point O, its axes are x_b, y_b, z_b), an accelerometer on each of the
  first three and a gyro on the last;
- three slide joints (the base: their axes span world x, y, z) and two hinges between the base
  and vdi_body, each driven by a motor (joint transmission); no ball or free joints.

Base motion is prescribed: at every evaluation the forces on the three slides are solved for so
that the base acceleration is exactly the profile's (a_x, a_y, a_z) at that time, whatever the
body does. MuJoCo's integrators hold applied forces over a step, so the plant integrates with
classic RK4 (the builtin plant's tableau, the profile at the stage times) over MuJoCo's forward
dynamics, one ``mj_forward`` per stage. The effort is the torque at the base on the body about
+x_b and +y_b (ros-api.md TwoAxisEffort); it is mapped to the hinges' generalized forces through
the body's rotational Jacobian (Q = J_rᵀ R τ_b), so any hinge order works. In the packaged model
(pitch outer, roll inner) the roll motor is exactly about x_b and the pitch motor carries
cos(roll) of the pitch torque.

MuJoCo is imported here only: everything else in vdi_sim runs without it.
"""

from dataclasses import dataclass
import math
import numbers
import os

import numpy as np

from vdi_sim.plant import PlantParams, PlantTruth, require_finite, require_positive
from vdi_sim.profiles import three_axis_acceleration
from vdi_sim.sensors import Geometry

SITE_NAMES = ('vdi_front', 'vdi_rear', 'vdi_left', 'vdi_gyro')
MODEL_NAME = 'vdi_pendulum.xml'
# Axial inertia (about z_b) written with PlantParams: a solid rod of radius 0.05 m,
# m rho^2 / 2 for the default mass; small against I_C but positive, as a body needs.
AXIAL_RADIUS = 0.05


def default_model_file():
    """Return the path of the packaged MJCF (source tree, else the installed share)."""
    source = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          'models', MODEL_NAME)
    if os.path.isfile(source):
        return source
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('vdi_sim'), 'models', MODEL_NAME)


@dataclass(frozen=True)
class TwoAxisTruth:
    """
    Ground truth of the 3-D plant at one instant, SI units, vectors as (x, y, z) tuples.

    dea, roll, pitch, roll_rate, pitch_rate, g_tilde are the quantities of
    vdi_msgs/TwoAxisInclination under the same names (rates for a steady DEA, as the estimator
    defines them). omega, omega_dot are in vdi_body; the base vectors in world; effort is the
    (roll, pitch) torque acting; gravity_roll, gravity_pitch are the REP-103 angles of the body
    from gravity (the hinge angles in the packaged model).
    """

    t: float
    dea: tuple
    roll: float
    pitch: float
    roll_rate: float
    pitch_rate: float
    g_tilde: float
    gravity_roll: float
    gravity_pitch: float
    omega: tuple
    omega_dot: tuple
    base_position: tuple
    base_velocity: tuple
    base_acceleration: tuple
    effort: tuple
    fallen: bool

    def planar(self) -> PlantTruth:
        """Return the pitch-plane truth (vdi_msgs/PendulumState fields) of this state."""
        return PlantTruth(
            t=self.t, beta=self.gravity_pitch, omega=self.omega[1], omega_dot=self.omega_dot[1],
            theta=self.pitch, phi=self.gravity_pitch - self.pitch, g_tilde=self.g_tilde,
            base_position=self.base_position[0], base_velocity=self.base_velocity[0],
            base_acceleration=self.base_acceleration[0],
            base_vertical_acceleration=self.base_acceleration[2], effort=self.effort[1],
            fallen=self.fallen)


def _tilt_angles(u):
    """Return REP-103 (roll, pitch) of a body whose 'up' in body axes is the unit vector u."""
    return math.atan2(u[1], u[2]), math.atan2(-u[0], math.hypot(u[1], u[2]))


def _tilt_rates(u, omega):
    """Return d/dt of _tilt_angles(u) for a fixed 'up' (u' = u x omega), body rate omega."""
    h2 = u[1] * u[1] + u[2] * u[2]
    return (omega[0] - u[0] * (u[1] * omega[1] + u[2] * omega[2]) / h2,
            (u[2] * omega[1] - u[1] * omega[2]) / math.sqrt(h2))


def _effort_pair(effort):
    roll, pitch = (float(e) for e in effort)
    require_finite('effort roll', roll)
    require_finite('effort pitch', pitch)
    return roll, pitch


class MujocoPlant:
    """Body on a universal joint on a base with prescribed acceleration, simulated by MuJoCo."""

    def __init__(self, model_file=None, profile=None, params=None, geometry=None,
                 left_offset=None, roll=0.0, pitch=0.0, roll_rate=0.0, pitch_rate=0.0,
                 fall_angle=None):
        """
        Load the model and start at the given hinge state on a resting base, t = 0.

        model_file: MJCF path, None for the packaged model. profile: t -> (a_h, a_z) or a
        Profile/Sum with three_axis(t) (None: base at rest). params (PlantParams), geometry
        (Geometry) and left_offset (m), when given, are written into the model (body mass,
        centre of mass, inertia with an axial AXIAL_RADIUS rod, hinge damping, gravity, fall
        angle; site positions); otherwise the model's own values hold. roll, pitch: angles of
        the hinges about x_b and y_b (the REP-103 angles in the packaged model), rad; rates
        rad/s. fall_angle (rad), when given, replaces the one of params (default pi/2), so that
        a user's model, whose own body values hold, still falls where configured. Raise
        ValueError on a model that lacks what the module docstring lists.
        """
        import mujoco
        self._mj = mujoco
        path = default_model_file() if model_file is None else model_file
        self._model = mujoco.MjModel.from_xml_path(path)
        self._data = mujoco.MjData(self._model)
        self._profile = profile
        self._find_parts()
        self._fall_angle = math.pi / 2
        if params is not None:
            self._write_params(params)
        if geometry is not None or left_offset is not None:
            self._write_geometry(geometry, left_offset)
        if fall_angle is not None:
            require_positive('fall_angle', fall_angle)
            self._fall_angle = float(fall_angle)
        self.reset(roll, pitch, roll_rate, pitch_rate)

    # -- model inspection ----------------------------------------------------------------

    def _find_parts(self):
        mj, m = self._mj, self._model
        if m.nq != m.nv:
            raise ValueError('the model has ball or free joints; only slides and hinges work')
        site_ids = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, name) for name in SITE_NAMES]
        missing = [n for n, i in zip(SITE_NAMES, site_ids) if i < 0]
        if missing:
            raise ValueError(f'the model lacks the sites {missing}')
        bodies = {int(m.site_bodyid[i]) for i in site_ids}
        if len(bodies) != 1:
            raise ValueError(f'the sites {SITE_NAMES} must be on one body')
        self._body = bodies.pop()
        self._site_ids = site_ids
        self._sensor_slices = {}
        wanted = {site_ids[0]: 'front', site_ids[1]: 'rear', site_ids[2]: 'left'}
        for s in range(m.nsensor):
            kind, obj = m.sensor_type[s], int(m.sensor_objid[s])
            if kind == mj.mjtSensor.mjSENS_ACCELEROMETER and obj in wanted:
                name = wanted[obj]
            elif kind == mj.mjtSensor.mjSENS_GYRO and obj == site_ids[3]:
                name = 'gyro'
            else:
                continue
            self._sensor_slices[name] = slice(m.sensor_adr[s], m.sensor_adr[s] + 3)
        missing = {'front', 'rear', 'left', 'gyro'} - self._sensor_slices.keys()
        if missing:
            raise ValueError(f'the model lacks the sensors on the sites for {sorted(missing)}')
        slides = [j for j in range(m.njnt) if m.jnt_type[j] == mj.mjtJoint.mjJNT_SLIDE]
        hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mj.mjtJoint.mjJNT_HINGE]
        if len(slides) != 3 or len(hinges) != 2:
            raise ValueError(f'the model needs 3 slide joints and 2 hinges, has {len(slides)} '
                             f'and {len(hinges)}')
        self._slide_dofs = np.array([m.jnt_dofadr[j] for j in slides])
        self._slide_qpos = np.array([m.jnt_qposadr[j] for j in slides])
        self._hinge_dofs = np.array([m.jnt_dofadr[j] for j in hinges])
        self._hinge_qpos = np.array([m.jnt_qposadr[j] for j in hinges])
        self._hinge_joints = hinges
        self._motors = []
        for dof in self._hinge_dofs:
            joint = int(m.dof_jntid[dof])
            motors = [a for a in range(m.nu) if m.actuator_trntype[a] == mj.mjtTrn.mjTRN_JOINT
                      and m.actuator_trnid[a, 0] == joint]
            if len(motors) != 1:
                raise ValueError(f'hinge {mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, joint)!r} '
                                 f'needs exactly one motor, has {len(motors)}')
            self._motors.append((motors[0], float(m.actuator_gear[motors[0], 0])))
        # Which hinge turns about x_b and which about y_b, at the model's reference pose.
        d = mj.MjData(m)
        mj.mj_kinematics(m, d)
        body_rotation = d.xmat[self._body].reshape(3, 3)
        axes = [body_rotation.T @ d.xaxis[j] for j in hinges]
        self._roll_index = int(np.argmax([abs(a[0]) for a in axes]))
        self._slide_axes = np.array([d.xaxis[j] for j in slides]).T
        if abs(np.linalg.det(self._slide_axes)) < 1e-9:
            raise ValueError('the three slide joints must span world x, y, z')
        self._slide_inverse = np.linalg.inv(self._slide_axes).tolist()
        self._mass_matrix = np.zeros((m.nv, m.nv))

    def _write_params(self, params):
        m = self._model
        b = self._body
        m.body_mass[b] = params.mass
        m.body_ipos[b] = (0.0, 0.0, params.com_distance)
        m.body_iquat[b] = (1.0, 0.0, 0.0, 0.0)
        axial = 0.5 * params.mass * AXIAL_RADIUS ** 2
        m.body_inertia[b] = (params.inertia_com, params.inertia_com, axial)
        m.dof_damping[self._hinge_dofs] = params.damping
        m.opt.gravity[:] = (0.0, 0.0, -params.gravity)
        self._fall_angle = float(params.fall_angle)

    def _write_geometry(self, geometry, left_offset):
        current, current_w = self.geometry
        geometry = current if geometry is None else geometry
        w = current_w if left_offset is None else float(left_offset)
        require_positive('left_offset', w)
        l_, half = geometry.sensor_distance, 0.5 * geometry.sensor_baseline
        positions = ((half, 0.0, l_), (-half, 0.0, l_), (0.0, w, l_), (0.0, 0.0, l_))
        for site, pos in zip(self._site_ids, positions):
            self._model.site_pos[site] = pos

    @property
    def geometry(self):
        """Return (Geometry(l, d), left_offset w) of the model's sites (vdi_body frame)."""
        front, rear, left, _ = (self._model.site_pos[i] for i in self._site_ids)
        distance = 0.5 * (front[2] + rear[2])
        return Geometry(float(distance), float(front[0] - rear[0])), float(left[1])

    @property
    def params(self) -> PlantParams:
        """Return the body's PlantParams as the model has them (I_C: the x_b inertia)."""
        m, b = self._model, self._body
        return PlantParams(
            mass=float(m.body_mass[b]), com_distance=float(np.linalg.norm(m.body_ipos[b])),
            inertia_com=float(m.body_inertia[b][0]),
            damping=float(m.dof_damping[self._hinge_dofs[self._roll_index]]),
            gravity=float(-m.opt.gravity[2]), fall_angle=self._fall_angle)

    @property
    def model(self):
        """Return the MjModel (e.g. for a viewer)."""
        return self._model

    # -- state ---------------------------------------------------------------------------

    def reset(self, roll=0.0, pitch=0.0, roll_rate=0.0, pitch_rate=0.0):
        """Restart at t = 0 with these hinge angles and rates, the base at rest at 0."""
        for name, value in (('roll', roll), ('pitch', pitch), ('roll_rate', roll_rate),
                            ('pitch_rate', pitch_rate)):
            require_finite(name, value)
        self._qpos = self._model.qpos0.copy()
        self._qvel = np.zeros(self._model.nv)
        order = (roll, pitch) if self._roll_index == 0 else (pitch, roll)
        rates = (roll_rate, pitch_rate) if self._roll_index == 0 else (pitch_rate, roll_rate)
        self._qpos[self._hinge_qpos] += order
        self._qvel[self._hinge_dofs] = rates
        self._t = 0.0
        self._fallen = False
        if self._tilt(self._qpos) >= self._fall_angle:
            raise ValueError(f'the initial attitude is at or beyond fall_angle = '
                             f'{self._fall_angle!r}: the body would start on the ground')

    @property
    def t(self) -> float:
        """Return the simulated time in s."""
        return self._t

    @property
    def fallen(self) -> bool:
        """Return True once the body has reached the ground (latched until reset)."""
        return self._fallen

    def _tilt(self, qpos):
        """Return the angle of z_b from world vertical at these joint positions."""
        d = self._data
        d.qpos[:] = qpos
        self._mj.mj_kinematics(self._model, d)
        return math.acos(max(-1.0, min(1.0, d.xmat[self._body][8])))

    def _base_acceleration(self, t):
        if self._profile is None or self._fallen:
            return (0.0, 0.0, 0.0)
        a = tuple(float(c) for c in three_axis_acceleration(self._profile, t))
        if not math.isfinite(sum(a)):
            raise ValueError(f'profile returned a non-finite base acceleration at t={t!r}: {a}')
        return a

    def _evaluate(self, t, qpos, qvel, effort):
        """
        Run MuJoCo's forward dynamics at this state; return (qacc, base acceleration).

        With M q'' = f + Q_s (f: every generalized force MuJoCo applies, Q_s: the slide forces
        that prescribe the base), the slide accelerations are given, the two hinge ones follow
        from their rows, and Q_s is left in qfrc_applied so that a final forward call makes
        d.qacc consistent (see truth).
        """
        mj, m, d = self._mj, self._model, self._data
        d.time = t
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.qfrc_applied[:] = 0.0
        mj.mj_kinematics(m, d)
        # A hinge's rotational Jacobian column is its world axis: Q_j = axis_j . (R tau_b).
        r = d.xmat[self._body].tolist()
        torque_world = [r[i] * effort[0] + r[i + 1] * effort[1] for i in (0, 3, 6)]
        for (actuator, gear), joint in zip(self._motors, self._hinge_joints):
            axis = d.xaxis[joint].tolist()
            d.ctrl[actuator] = sum(a * w for a, w in zip(axis, torque_world)) / gear
        mj.mj_forward(m, d)
        mj.mj_fullM(m, d, self._mass_matrix)
        # Plain floats: on 5 x 5, numpy's per-call overhead is most of the cost.
        mass = self._mass_matrix.tolist()
        qacc = d.qacc.tolist()
        forces = [sum(row[j] * qacc[j] for j in range(len(qacc))) for row in mass]
        base_acc = self._base_acceleration(t)
        (b0, b1, b2), (r0, r1) = self._slide_dofs, self._hinge_dofs
        for dof, row in zip((b0, b1, b2), self._slide_inverse):
            qacc[dof] = row[0] * base_acc[0] + row[1] * base_acc[1] + row[2] * base_acc[2]
        rhs0 = forces[r0] - mass[r0][b0] * qacc[b0] - mass[r0][b1] * qacc[b1] \
            - mass[r0][b2] * qacc[b2]
        rhs1 = forces[r1] - mass[r1][b0] * qacc[b0] - mass[r1][b1] * qacc[b1] \
            - mass[r1][b2] * qacc[b2]
        m00, m01, m10, m11 = mass[r0][r0], mass[r0][r1], mass[r1][r0], mass[r1][r1]
        det = m00 * m11 - m01 * m10
        qacc[r0] = (m11 * rhs0 - m01 * rhs1) / det
        qacc[r1] = (m00 * rhs1 - m10 * rhs0) / det
        for dof in (b0, b1, b2):
            d.qfrc_applied[dof] = sum(mass[dof][j] * qacc[j] for j in range(len(qacc))) \
                - forces[dof]
        qacc = np.array(qacc)
        return qacc, base_acc

    # -- outputs -------------------------------------------------------------------------

    def truth(self, effort=(0.0, 0.0)) -> TwoAxisTruth:
        """Return the ground truth at the current state with this (roll, pitch) effort."""
        effort = _effort_pair(effort)
        mj, m, d = self._mj, self._model, self._data
        _, base_acc = self._evaluate(self._t, self._qpos, self._qvel,
                                     (0.0, 0.0) if self._fallen else effort)
        mj.mj_forward(m, d)
        if self._fallen:
            # Lying on the ground: at rest, whatever the (groundless) model would do.
            d.qacc[:] = 0.0
            mj.mj_rnePostConstraint(m, d)
            mj.mj_sensorAcc(m, d)
        mj.mj_rnePostConstraint(m, d)
        rotation = d.xmat[self._body].reshape(3, 3)
        velocity = np.zeros(6)
        acceleration = np.zeros(6)
        mj.mj_objectVelocity(m, d, mj.mjtObj.mjOBJ_BODY, self._body, velocity, 1)
        mj.mj_objectAcceleration(m, d, mj.mjtObj.mjOBJ_BODY, self._body, acceleration, 1)
        omega = tuple(float(w) for w in velocity[:3])
        base_force = rotation.T @ (np.array(base_acc) - m.opt.gravity)
        g_tilde = float(np.linalg.norm(base_force))
        dea = tuple(float(c) for c in base_force / g_tilde)
        roll, pitch = _tilt_angles(dea)
        roll_rate, pitch_rate = _tilt_rates(dea, omega)
        gravity_roll, gravity_pitch = _tilt_angles(rotation[2])
        return TwoAxisTruth(
            t=self._t, dea=dea, roll=roll, pitch=pitch, roll_rate=roll_rate,
            pitch_rate=pitch_rate, g_tilde=g_tilde, gravity_roll=gravity_roll,
            gravity_pitch=gravity_pitch, omega=omega,
            omega_dot=tuple(float(a) for a in acceleration[:3]),
            base_position=tuple(float(x) for x in self._slide_axes @ (
                self._qpos[self._slide_qpos] - m.qpos0[self._slide_qpos])),
            base_velocity=tuple(float(v) for v in self._slide_axes @ self._qvel[self._slide_dofs]),
            base_acceleration=tuple(float(a) for a in base_acc),
            effort=(0.0, 0.0) if self._fallen else effort, fallen=self._fallen)

    def readings(self):
        """
        Return MuJoCo's noise-free (front, rear, left, gyro) of the last truth() call.

        Accelerometers: specific force in m/s^2; gyro: body rate in rad/s; site frames (the
        sites' axes are vdi_body's in the packaged model).
        """
        data = self._data.sensordata
        return tuple(data[self._sensor_slices[name]].copy()
                     for name in ('front', 'rear', 'left', 'gyro'))

    # -- integration ---------------------------------------------------------------------

    def step(self, effort, dt, substeps=1):
        """
        Advance by dt with the (roll, pitch) effort held, in `substeps` RK4 steps.

        Stop integrating at the substep where the tilt of z_b reaches fall_angle (fallen
        latches, rates zeroed); a fallen plant only advances t. Raise ValueError on a
        non-finite effort, dt <= 0 or substeps < 1.
        """
        effort = _effort_pair(effort)
        require_positive('dt', dt)
        if (isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral)
                or substeps < 1):
            raise ValueError(f'substeps must be an integer >= 1, got {substeps!r}')
        t_end = self._t + dt
        if self._fallen:
            self._t = t_end
            return
        h = dt / substeps
        q, v = self._qpos.copy(), self._qvel.copy()
        for i in range(substeps):
            t = self._t + i * h
            a1, _ = self._evaluate(t, q, v, effort)
            v2 = v + 0.5 * h * a1
            a2, _ = self._evaluate(t + 0.5 * h, q + 0.5 * h * v, v2, effort)
            v3 = v + 0.5 * h * a2
            a3, _ = self._evaluate(t + 0.5 * h, q + 0.5 * h * v2, v3, effort)
            v4 = v + h * a3
            a4, _ = self._evaluate(t + h, q + h * v3, v4, effort)
            q = q + h / 6.0 * (v + 2.0 * (v2 + v3) + v4)
            v = v + h / 6.0 * (a1 + 2.0 * (a2 + a3) + a4)
            if not np.all(np.isfinite(q + v)):
                raise ValueError(f'integration made the state non-finite at t={t + h!r}; the '
                                 'step is discarded, the state left unchanged')
            if self._tilt(q) >= self._fall_angle:
                self._fallen = True
                v = np.zeros_like(v)
                break
        self._t = t_end
        self._qpos, self._qvel = q, v
