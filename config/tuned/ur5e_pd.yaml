# pd tuned by `tde tune` (trial 893 of 960, cmaes, seed 20): cost 0.000729687 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/ur5e_pd.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    position_limits: [-6.2832, 6.2832, -6.2832, 6.2832, -3.1416, 3.1416, -6.2832, 6.2832, -6.2832, 6.2832,
      -6.2832, 6.2832]
    controller: pd
    trajectory: sinusoid
    sinusoid:
      amplitude: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
      omega: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    fotsmc_pid:
      second_tde: false
      K: [30.0, 30.0, 30.0, 30.0, 30.0, 30.0]
      Kp: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      Ki: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      Kd: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      alpha: [0.08, 0.25, 0.2, 0.04, 0.04, 0.04]
      K1: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    fotsmc:
      second_tde: false
      K: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
      alpha: [0.08, 0.25, 0.2, 0.04, 0.04, 0.04]
      K1: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    pd:
      Kp: [13853.327641832326, 90856.7732469162, 72418.5962750377, 72902.37244586817, 2174.9997433043523,
        12061.298301931596]
      Kd: [987.4770879391598, 87.323674876393, 209.6035730428967, 165.04832111367614, 49.0388991183424,
        38.528507045940614]
/**/plant:
  ros__parameters:
    model: package://tde_control/models/ur5e.xml
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    effort_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    initial_position: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    friction: none
