# Closed-loop demo on two axes (vdi-model.md section 9): the MuJoCo sim (body on a universal
# joint, base moving in x, y, z), the estimator and the controller with axes 2, in lockstep,
# faster than real time, on simulated time. From roll 6 deg, pitch 8 deg:
#   ros2 run vdi_bringup bringup config/two_axis_demo.yaml
# `./vdi demo two-axis` runs it on a still base and on a ship-like one (the `ship` parameters
# of vdi_bringup.demo: surge, sway and heave sines of different periods).
# Format: vdi_bringup/system.py. Parameters: config/vdi.yaml, then config/paper_torque.yaml
# (Table I and the paper's gains, used on each axis); the mappings add what two axes need.
system:
  startup_timeout: 30.0
nodes:
  # Estimator and controller first, so that they are subscribed when the sim starts stepping.
  - name: vdi_estimator
    package: vdi_estimator
    executable: estimator_node
    namespace: /vdi
    parameters:
      - vdi.yaml
      - paper_torque.yaml
      - use_sim_time: true
        effort_wait: 1.0           # lockstep: wait for the answer as long as the sim does
        axes: 2                    # also two_axis_inclination, from imu/left
        actuation: none            # the torques go on two_axis_effort, not on effort
    required: true
  - name: vdi_controller
    package: vdi_controller
    executable: controller_node
    namespace: /vdi
    parameters:
      - vdi.yaml
      - paper_torque.yaml
      - use_sim_time: true
        axes: 2                    # two_axis_inclination -> two_axis_effort
    required: true
  - name: vdi_sim
    package: vdi_sim
    executable: sim_node
    namespace: /vdi
    parameters:
      - vdi.yaml
      - paper_torque.yaml
      - backend: mujoco
        initial_roll: 0.10472      # rad (6 deg)
        initial_beta: 0.13963      # rad (8 deg): the pitch
        lockstep: true             # each sample waits for the two-axis effort that answers it
        real_time_factor: 0.0      # as fast as the loop goes
        publish_clock: true        # /clock for the others' use_sim_time
    required: true
