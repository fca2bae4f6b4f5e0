# Default parameters of the vdi suite (SI units, angles in rad). Top-level keys are node names;
# '/**' holds what several nodes must agree on. Start a node with
#   ros2 run vdi_sim sim_node --ros-args --params-file config/vdi.yaml
# The plant is the paper's Table I with I_C = m L^2 / 12 (vdi-model.md section 4).
/**:
  ros__parameters:
    sensor_distance: 2.0       # l, m: base O to the sensor point P along the body
    sensor_baseline: 0.25      # d, m: front to rear accelerometer across the body
    gravity: 9.81              # m/s^2
    # Sensor frames in vdi_body: [roll, pitch, yaw] rad, R = Rz(yaw) Ry(pitch) Rx(roll),
    # v_body = R v_sensor. The sim publishes its readings rotated by them (read-only there), the
    # estimator rotates them back (settable at run time); a real robot's come from
    # calibrate_mounting.
    front_rotation: [0.0, 0.0, 0.0]
    rear_rotation: [0.0, 0.0, 0.0]
    gyro_rotation: [0.0, 0.0, 0.0]
    # Two axes (backend mujoco, estimator axes 2): the LEFT accelerometer at P + left_offset y_b.
    left_rotation: [0.0, 0.0, 0.0]
    left_offset: 0.25          # w, m

# vdi_sim: real_time_factor, lockstep, lockstep_timeout, effort_timeout and paused can be set at
# run time; the others are read-only.
/**/vdi_sim:
  ros__parameters:
    backend: builtin           # builtin (planar) | mujoco (3-D: roll and pitch, base in x, y, z)
    model_file: ''             # MJCF for mujoco; empty: the packaged model
    rate_hz: 100.0             # sensor sample rate, Hz
    substeps: 4                # RK4 steps per sample
    mass: 85.0                 # m, kg
    com_distance: 1.25         # r_C, m
    inertia_com: 22.95         # I_C, kg m^2 (m L^2 / 12, L = 1.8 m)
    damping: 2.0               # K_d, N m s/rad
    actuation: torque          # torque | acceleration
    initial_beta: 0.1745       # rad (10 deg)
    initial_omega: 0.0         # rad/s
    initial_roll: 0.0          # rad (mujoco only)
    initial_roll_rate: 0.0     # rad/s (mujoco only)
    accel_noise_density: 1.57e-3   # m/s^2/sqrt(Hz), ADXL213 (160 ug/sqrt(Hz))
    gyro_noise_density: 2.62e-4    # rad/s/sqrt(Hz), ADXRS450 (0.015 deg/s/sqrt(Hz))
    gyro_bias: 0.0             # rad/s
    seed: 0
    base_profile: none         # none | step | square | sine
    base_amplitude: 2.0        # m/s^2
    base_period: 4.0           # s
    heave_amplitude: 0.0       # m/s^2, vertical sine
    heave_period: 4.0          # s
    sway_amplitude: 0.0        # m/s^2, sideways (world y) sine (mujoco only)
    sway_period: 4.0           # s
    real_time_factor: 1.0      # 1 = wall clock, 0 = as fast as possible
    lockstep: false            # wait for the effort answering each sample
    lockstep_timeout: 1.0      # s of wall time
    paused: false              # true: publish and step nothing (addition to ros-api.md)
    start_when_matched: false  # sample 0 waits for the loop also without lockstep (addition)
    effort_timeout: 0.1        # s of sim time; an older effort drops to zero
    fall_angle: 1.5708         # rad
    publish_clock: false

/**/vdi_estimator:
  ros__parameters:
    axes: 1                    # 1 | 2: also two_axis_inclination from imu/left (read-only)
    mode: fused                # fused | closed_form (the paper's, sample by sample)
    actuation: torque          # none | torque | acceleration: what the commands on effort are
    effort_wait: 0.0           # s a set waits for the effort answering the previous one (lockstep)
    centripetal_source: accelerometers   # accelerometers | gyro
    sync_tolerance: 0.0004     # s, front/rear/gyro stamps that belong to one sample
    gyro_timeout: 0.1          # s
    min_g_tilde: 2.0           # m/s^2, below: free fall, INVALID
    calibration_duration: 2.0  # s of samples averaged by the calibration services
    max_future: 1.0            # s: a stamp further ahead of the node clock or other inputs is rejected
    gyro_bias: 0.0             # rad/s, written by estimator/calibrate_gyro
    accel_bias_front: [0.0, 0.0, 0.0]   # m/s^2, written by estimator/calibrate_accelerometers
    accel_bias_rear: [0.0, 0.0, 0.0]
    accel_noise_variance: 1.23e-4   # (m/s^2)^2 when a message has no covariance (ADXL213, 100 Hz)
    gyro_noise_variance: 3.43e-6    # (rad/s)^2 when a message has no covariance (ADXRS450, 100 Hz)
    rest_gyro_tolerance: 0.005      # rad/s of gyro std above its noise allowed while calibrating
    rest_accel_tolerance: 0.05      # m/s^2 of accelerometer std above its noise allowed
    front_frame_id: vdi_front       # expected frame_id of imu/front
    rear_frame_id: vdi_rear
    gyro_frame_id: vdi_gyro
    left_frame_id: vdi_left         # axes 2
    body_frame_id: vdi_body         # frame_id of the inclination
    queue_depth: 1000               # input and output queue depth: 1 s at 1 kHz (read-only)

/**/vdi_controller:
  ros__parameters:
    # Also uses the shared 'gravity' (acceleration mode regressor).
    mode: torque               # torque | acceleration; a switch loads that mode's preset below
    acceleration_target: dea   # dea (lean onto the DEA, the paper) | upright
    # The active mode's gains. Unset at start-up, or not given in the same set as a switch of
    # 'mode', they take the mode's preset (torque.* / acceleration.*). Lists: 3 elements in
    # torque mode, 4 in acceleration mode. Any change restarts the adaptation.
    alpha: 4.0                 # r = de/dt + alpha e, > 0.5
    k: 2.0                     # gain on r, > 0.5
    gamma: [1000.0, 1000.0, 1000.0]              # diagonal of Gamma, order of theta_hat
    theta_hat_initial: [0.0, 0.0, 0.0]           # torque: [K_d, m r_C, I_O]
    theta_hat_min: [0.0, 0.0, 0.0]               # projection bounds (-.inf / .inf: none)
    theta_hat_max: [100.0, 1000.0, 2000.0]
    effort_limit: 1000.0       # N m (torque) or N (acceleration)
    max_inclination: 1.2       # rad, < pi/2, on |theta| (torque), |beta| (accel.): FALLEN to reset
    # Settled gain set (off: settled_alpha = settled_k = 0): once the filtered error has stayed
    # within settle_band for settle_dwell the law runs on settled_alpha / settled_k, and on
    # alpha / k again beyond release_band; only while the estimate's sd of the watched angle is
    # at least settle_min_sd (the closed form's 0.74 deg, not the fused 0.02 deg). tune sets it.
    settled_alpha: 0.0         # 0 or > 0.5; 0: alpha throughout
    settled_k: 0.0             # 0 or > 0.5; 0: k throughout
    settle_band: 0.01          # rad
    release_band: 0.02         # rad, > settle_band
    settle_dwell: 0.3          # s
    settle_filter: 1.0         # s, complementary filter of the error (settled law); 0: raw
    settle_min_sd: 0.0017453292519943296    # rad (0.1 deg); 0: always
    input_timeout: 0.1         # s of node time without a usable inclination: STALE_INPUT, effort 0
    enabled: true              # false: HOLD, effort 0
    forward_command_topic: ''  # e.g. /effort_controller/commands (ros2_control); empty: off
    learned_file: ''           # controller/save_learned writes theta_hat here (a parameter file)
    axes: 1                    # 1 | 2: two_axis_inclination -> two_axis_effort (torque; read-only)
    # Mode presets (additions to ros-api.md): the paper's gains, projection bounds around the
    # default plant, effort limits. Changing one takes effect at the next switch to its mode.
    torque:                    # vdi-model.md section 5; theta_hat = [K_d, m r_C, I_O]
      alpha: 4.0
      k: 2.0
      gamma: [1000.0, 1000.0, 1000.0]
      theta_hat_initial: [0.0, 0.0, 0.0]
      theta_hat_min: [0.0, 0.0, 0.0]
      theta_hat_max: [100.0, 1000.0, 2000.0]
      effort_limit: 1000.0     # N m
      max_inclination: 1.2     # rad, on theta
      settled_alpha: 0.0
      settled_k: 0.0
      settle_band: 0.01
      release_band: 0.02
      settle_dwell: 0.3
      settle_filter: 1.0
      settle_min_sd: 0.0017453292519943296
    acceleration:              # section 6; theta_hat = [K_d/r_C, I_C/r_C, m, m r_C]
      alpha: 1.0
      k: 4.0
      gamma: [25.0, 25.0, 25.0, 25.0]
      theta_hat_initial: [0.0, 0.0, 0.0, 0.0]
      theta_hat_min: [0.0, 0.0, 0.0, 0.0]
      theta_hat_max: [50.0, 500.0, 1000.0, 1000.0]
      effort_limit: 5000.0     # N
      max_inclination: 1.3     # rad, on beta (the DEA target settles near 0.9)
      settled_alpha: 0.0
      settled_k: 0.0
      settle_band: 0.01
      release_band: 0.02
      settle_dwell: 0.3
      settle_filter: 1.0
      settle_min_sd: 0.0017453292519943296
