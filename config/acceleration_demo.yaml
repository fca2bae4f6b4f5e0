# Closed-loop demo, acceleration mode (the paper's "postural throttle", section IV-B, Figs 6-8):
# sim + estimator + controller in lockstep, faster than real time, on simulated time.
#   ros2 run vdi_bringup bringup config/acceleration_demo.yaml
# Format: vdi_bringup/system.py (README: "Bring-up and tools"). Parameters: config/vdi.yaml,
# then config/paper_acceleration.yaml (Table I and the paper's gains); the mappings add only what
# this demo needs: lockstep, as fast as possible, simulated time. More changes from the command
# line, e.g. bringup config/acceleration_demo.yaml -p vdi_sim:initial_beta:=0.12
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
      - paper_acceleration.yaml
      - use_sim_time: true
        effort_wait: 1.0           # lockstep: wait for the answer as long as the sim does
    required: true
  - name: vdi_controller
    package: vdi_controller
    executable: controller_node
    namespace: /vdi
    parameters:
      - vdi.yaml
      - paper_acceleration.yaml
      - use_sim_time: true
    required: true
  - name: vdi_sim
    package: vdi_sim
    executable: sim_node
    namespace: /vdi
    parameters:
      - vdi.yaml
      - paper_acceleration.yaml
      - lockstep: true             # each sample waits for the effort that answers it
        real_time_factor: 0.0      # as fast as the loop goes
        publish_clock: true        # /clock for the others' use_sim_time
    required: true
