# Parameters of the `estimator` node (ROS 2 params file; `delan replay` reads the same section).
# ros2 run delan_ros estimator --ros-args --params-file params/estimator.yaml -p model:=model.pt
# Every number has a physical range (delan_ros/estimation/limits.py, the one table): a value outside
# it stops the start with one error line (exit 1) and is refused by `ros2 param set` with the reason
# (`ros2 param describe /estimator NAME` shows the range).
# A model file that cannot be used (unreadable, NaN / inf weights, trained for another robot than
# robot / ur_type) is not replaced by another model: the node publishes no estimate and reports
# ERROR with the reason on /diagnostics until restarted with a usable one.
estimator:
  ros__parameters:
    model: ""                 # trained model (.pt, delan train) or overlay (.yaml, delan diagnose
                              # --write-overlay); "" or "nominal": the bare nominal model (WARN)
    robot: ""                 # robot type (ur3 ... ur30, docs/robots.md) or a params YAML; "": the
                              # model's robot (as delan replay), ur10e for the nominal model; set and
                              # different from the model's: refused (ERROR, no estimate)
    ur_type: ""               # the UR driver's name for it; when set, it wins over robot
    # Topics default to CONTRACT section 2 (delan_ros/topics.py) as relative names (joint_states,
    # delan/collision, ...: --ros-args -r __ns:=/ur moves them); override with e.g.
    # joint_states_topic, motor_currents_topic, wrench_topic, predicted_currents_topic,
    # external_torque_topic, collision_residual_topic, collision_topic, estimated_wrench_topic,
    # collision_event_topic, robot_mode_topic, safety_mode_topic, freedrive_topic.
    tf_prefix: ""             # joint-name prefix of the UR driver (ur_ for ur_shoulder_pan_joint);
                              # "": a common prefix is detected
    tcp_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # TCP in tool0 [m, rotation vector rad], as the pendant
                              # shows it: moves a wrench in frame tool0_controller to tool0
    qos_depth: 100            # history depth of every subscription / publisher
    qos_reliability: best_effort  # best_effort (sensor data) or reliable
    # Inputs
    effort_is: current        # what /joint_states effort holds: current [A] or torque [N m]
    current_source: auto      # auto: /motor_currents when it publishes, else /joint_states effort
    use_wrench: true          # match the wrench topic when it publishes (J^T F for comparison)
    sync_tolerance_s: 0.001   # stamps closer than this are the same sample
    sync_max_wait_s: 0.02     # longest wait for a partner message (stamp time)
    stream_timeout_s: 0.2     # a partner silent this long is not waited for
    reset_jump_s: 0.5         # stamps going back further than this reset (bag looping)
    max_gap_s: 0.1            # a longer gap between samples restarts filter and observer
    rate_hz: 0.0              # acceleration-filter design rate; 0: the measured input rate
    accel_cutoff_hz: 25.0     # causal qdd low-pass cutoff (delay ~ 0.225 / cutoff + dt / 2)
    # Robot set-up (changeable at runtime: ros2 param set /estimator payload_mass 2.5)
    gravity: [0.0, 0.0, -9.81]       # [m/s^2] in base (non-standard mounting)
    payload_mass: 0.0                # [kg]
    payload_com: [0.0, 0.0, 0.0]     # [m] in tool0 (as ur_msgs/SetPayload)
    # Momentum observer and collision detection (per joint)
    observer_gain: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]     # [1/s]
    # Thresholds for a real UR10e (model error + unmodelled friction; docs/estimation.md says how
    # they were chosen and how to tune them). Simulation: params/estimator_sim.yaml.
    threshold_static: [30.0, 30.0, 25.0, 8.0, 8.0, 8.0]          # [N m]
    threshold_velocity: [10.0, 10.0, 8.0, 2.0, 2.0, 2.0]         # [N m s/rad] x |qd|
    # [N m s^2/rad] x |qdd| (causal estimate): model error grows with acceleration (inertia, friction
    # at velocity reversals); chosen on contact-free train-split runs (docs/estimation.md)
    threshold_acceleration: [40.0, 60.0, 20.0, 2.0, 2.0, 2.0]
    # With a calibrated model (delan calibrate; delan train does it; the bundled model is) the
    # thresholds above are not used: per joint z* x sigma(state) of the model's contact-free
    # residual spread, z* from this one number (docs/estimation.md, "Contact sensing on the real arm")
    false_alarms_per_hour: 0.1
    contact_statistic: force  # force: chi-square on the tool0 force (low-passed); joint: per-joint; chi2: over the joints
    release_ratio: 0.5        # release below this fraction of the threshold ...
    release_s: 0.05           # ... held this long
    collision_without_model: false  # true: detection with the bare nominal model too (false collisions)
    effort_check_samples: 250 # samples to decide whether efforts look like the other kind, and the
                              # window of the joint-label check (currents fitting other joints)
    latency_samples: 1        # 1: outputs one sample (2 ms) late, with the motor models' rotor term
    # Sensorless tool wrench on delan/wrench (tool0; docs/estimation.md); service ~/zero_wrench
    wrench_mode: wrench       # wrench (force + moment) or force (a point force at tool0, moments 0)
    wrench_source: residual   # joint torque solved from: residual (observer) or external_torque
    wrench_damping: 0.05      # damped least squares near singularities (x the largest singular value)
    wrench_moment_test: 11.34 # wrench mode: moments under this chi-square(3) are those of a contact
                              # point (wrench_lever_arm), above it free (6-D)
    wrench_lever_arm: 0.0     # [m] > 0: contacts act within about this of tool0, moment prior M = r x F,
                              # |r| ~ this; 0: a point force at tool0 (moments 0). 0 on the real-data
                              # benchmark's verdict (0.05: 20 N z error 6.8 instead of 5.0 N, docs/estimation.md)
    wrench_max_std: 25.0      # [N, N m] directions known worse are unobservable: left out (status
                              # on delan/wrench_status, estimated_wrench_status_topic)
    wrench_gate: true         # calibrated model: the wrench is 0 while no contact is detected
    # Collision gate: robot_mode_topic, safety_mode_topic (std_msgs/Int32, RTDE codes) and
    # freedrive_topic (std_msgs/Bool) pause detection unless running normally (topics.py defaults)
    diagnostics_period_s: 1.0 # /diagnostics publishing period [s]
