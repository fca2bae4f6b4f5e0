# Default parameters of the vdi suite (SI units, angles in rad). Top-level keys are node names;
# '/**' holds what several nodes must agree on. Start a node with
#   ros2 run vdi_sim sim_node --ros-args --params-file config/vdi.yaml
# The plant is the paper's Table I with I_C = m L^2 / 12 (vdi-model.md section 4).
/**:
  ros__parameters:
    sensor_distance: 2.0       # l, m: base O to the sensor point P along the body
    sensor_baseline: 0.25      # d, m: front to rear accelerometer across the body
    gravity: 9.81              # m/s^2

/**/vdi_sim:
  ros__parameters:
    rate_hz: 100.0             # sensor sample rate, Hz
    substeps: 4                # RK4 steps per sample
    mass: 85.0                 # m, kg
    com_distance: 1.25         # r_C, m
    inertia_com: 22.95         # I_C, kg m^2 (m L^2 / 12, L = 1.8 m)
    damping: 2.0               # K_d, N m s/rad
    actuation: torque          # torque | acceleration
    initial_beta: 0.1745       # rad (10 deg)
    initial_omega: 0.0         # rad/s
    accel_noise_density: 1.57e-3   # m/s^2/sqrt(Hz), ADXL213 (160 ug/sqrt(Hz))
    gyro_noise_density: 2.62e-4    # rad/s/sqrt(Hz), ADXRS450 (0.015 deg/s/sqrt(Hz))
    gyro_bias: 0.0             # rad/s
    seed: 0
    base_profile: none         # none | step | square | sine
    base_amplitude: 2.0        # m/s^2
    base_period: 4.0           # s
    heave_amplitude: 0.0       # m/s^2, vertical sine
    heave_period: 4.0          # s
    real_time_factor: 1.0      # 1 = wall clock, 0 = as fast as possible
    lockstep: false            # wait for the effort answering each sample
    lockstep_timeout: 1.0      # s of wall time
    effort_timeout: 0.1        # s of sim time; an older effort drops to zero
    fall_angle: 1.5708         # rad
    publish_clock: false

/**/vdi_estimator:
  ros__parameters:
    mode: closed_form          # closed_form | fused
    centripetal_source: accelerometers   # accelerometers | gyro
    sync_tolerance: 0.0004     # s, front/rear/gyro stamps that belong to one sample
    gyro_timeout: 0.1          # s
    min_g_tilde: 2.0           # m/s^2, below: free fall, INVALID
    calibration_duration: 2.0  # s

/**/vdi_controller:
  ros__parameters:
    mode: torque               # torque | acceleration
    acceleration_target: dea   # dea | upright
    alpha: 4.0
    k: 2.0
    gamma: [1000.0, 1000.0, 1000.0]              # diagonal of Gamma, order of theta_hat
    theta_hat_initial: [0.0, 0.0, 0.0]           # [K_d, m r_C, I_O]
    theta_hat_min: [0.0, 0.0, 0.0]
    theta_hat_max: [100.0, 1000.0, 2000.0]
    effort_limit: 1000.0       # N m (torque) or N (acceleration)
    input_timeout: 0.1         # s without a valid inclination: STALE_INPUT, effort 0
    max_inclination: 1.2       # rad; beyond: FALLEN until reset
    enabled: true
    forward_command_topic: ''  # e.g. /effort_controller/commands (ros2_control)
