# The paper's acceleration-mode experiment, the "postural throttle" (Vikas & Crane, Humanoids
# 2010, section IV-B, Figs 6-8): Table I and the paper's gains. Use alone or after
# config/vdi.yaml:
#   ros2 run vdi_sim sim_node --ros-args --params-file config/vdi.yaml \
#     --params-file config/paper_acceleration.yaml
# Table I is inconsistent (m r_C^2 > I_O = m L^2 / 3); the plant uses I_C = m L^2 / 12 as in
# vdi-model.md section 4 (the literal reading makes every run blow up). The loop runs at 100 Hz
# (at 10 Hz two of four runs fall, vdi-model.md section 6).
/**:
  ros__parameters:
    sensor_distance: 2.0       # l, m
    sensor_baseline: 0.25      # d, m
    gravity: 9.81              # m/s^2

/**/vdi_sim:
  ros__parameters:
    rate_hz: 100.0             # Hz (paper: 10 Hz sensors, see above)
    mass: 85.0                 # m, kg
    com_distance: 1.25         # r_C ("R"), m
    inertia_com: 22.95         # I_C = m L^2 / 12, L = 1.8 m
    damping: 2.0               # K_d, N m s/rad
    actuation: acceleration    # effort = horizontal force on a massless base
    initial_beta: 0.2618       # rad (15 deg); the spec's reference runs use 15-30 deg
    initial_omega: 0.0         # rad/s
    accel_noise_density: 1.57e-3   # m/s^2/sqrt(Hz), ADXL213
    gyro_noise_density: 2.62e-4    # rad/s/sqrt(Hz), ADXRS450
    gyro_bias: 0.0             # rad/s
    base_profile: none         # a_h follows from the force
    heave_amplitude: 0.0       # m/s^2

# vdi_estimator: the defaults of config/vdi.yaml, but the effort is the base force: the DEA
# moves with it.
/**/vdi_estimator:
  ros__parameters:
    actuation: acceleration

# vdi_controller: the paper's gains (vdi-model.md section 6) with this project's projection
# bounds, effort limit and fall angle (the acceleration.* preset of config/vdi.yaml). Every
# mode-dependent parameter is given: the flat gains of config/vdi.yaml are the torque mode's
# (3-element lists), so leaving one out would fail after it.
/**/vdi_controller:
  ros__parameters:
    mode: acceleration
    acceleration_target: dea   # the paper's behaviour
    alpha: 1.0
    k: 4.0
    gamma: [25.0, 25.0, 25.0, 25.0]              # Gamma = 25 I_4
    theta_hat_initial: [0.0, 0.0, 0.0, 0.0]      # [K_d/r_C, I_C/r_C, m, m r_C]
    theta_hat_min: [0.0, 0.0, 0.0, 0.0]
    theta_hat_max: [50.0, 500.0, 1000.0, 1000.0]
    effort_limit: 5000.0       # N
    max_inclination: 1.3       # rad, on beta (the DEA target settles near 0.9)
