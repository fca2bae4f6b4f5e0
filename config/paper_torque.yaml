# The paper's torque-mode experiment (Vikas & Crane, Humanoids 2010, section IV-A, Figs 4/5):
# Table I and the paper's gains. Use alone or after config/vdi.yaml:
#   ros2 run vdi_sim sim_node --ros-args --params-file config/vdi.yaml \
#     --params-file config/paper_torque.yaml
# Table I is inconsistent (m r_C^2 > I_O = m L^2 / 3); the plant uses I_C = m L^2 / 12 as in
# vdi-model.md section 4. The paper's sensors sample at 10 Hz; sampled at 10 Hz its gains
# diverge (vdi-model.md section 5), so the loop runs at 100 Hz with the datasheet noise.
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
    actuation: torque
    initial_beta: 0.1745       # rad (10 deg); the spec's reference runs use 7-10 deg
    initial_omega: 0.0         # rad/s
    accel_noise_density: 1.57e-3   # m/s^2/sqrt(Hz), ADXL213
    gyro_noise_density: 2.62e-4    # rad/s/sqrt(Hz), ADXRS450
    gyro_bias: 0.0             # rad/s
    base_profile: none         # base at rest
    heave_amplitude: 0.0       # m/s^2

# vdi_estimator: the defaults of config/vdi.yaml (the fused estimator). Section owned by the estimator.

# vdi_controller: the paper's gains (vdi-model.md section 5) with this project's projection
# bounds, effort limit and fall angle (the torque.* preset of config/vdi.yaml). Every
# mode-dependent parameter is given, so the file works alone and after config/vdi.yaml.
/**/vdi_controller:
  ros__parameters:
    mode: torque
    alpha: 4.0
    k: 2.0
    gamma: [1000.0, 1000.0, 1000.0]              # Gamma = 1e3 I_3
    theta_hat_initial: [0.0, 0.0, 0.0]           # [K_d, m r_C, I_O]
    theta_hat_min: [0.0, 0.0, 0.0]
    theta_hat_max: [100.0, 1000.0, 2000.0]
    effort_limit: 1000.0       # N m
    max_inclination: 1.2       # rad, on theta
