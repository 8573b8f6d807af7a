# fotsmc tuned by `tde tune` (trial 913 of 960, cmaes, seed 20): cost 3.58078e-05 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/ur5e_fotsmc.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    position_limits: [-6.2832, 6.2832, -6.2832, 6.2832, -3.1416, 3.1416, -6.2832, 6.2832, -6.2832, 6.2832,
      -6.2832, 6.2832]
    controller: fotsmc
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
    pd:
      Kp: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
      Kd: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0]
    fotsmc:
      K: [179.96040852860958, 179.96040852860958, 179.96040852860958, 179.96040852860958, 179.96040852860958,
        179.96040852860958]
      gamma: 0.06168902780653889
      alpha: [0.651731493254527, 0.6535356790424596, 0.21551808043663037, 0.04120441150169793, 0.03639325322525837,
        0.04713551018640195]
      lam: 1.1912559765529296
      K1: [3753.23295273024, 3753.23295273024, 3753.23295273024, 3753.23295273024, 3753.23295273024, 3753.23295273024]
      phi: 1.9704227345413279
      accel_source: backdiff
      second_tde: false
      fractional: rl
      fractional_memory: bounded
/**/plant:
  ros__parameters:
    model: package://tde_control/models/ur5e.xml
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    effort_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    initial_position: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    friction: none
