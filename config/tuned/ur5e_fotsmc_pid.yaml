# fotsmc_pid tuned by `tde tune` (trial 905 of 960, cmaes, seed 20): cost 3.34779e-05 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/ur5e_fotsmc_pid.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    position_limits: [-6.2832, 6.2832, -6.2832, 6.2832, -3.1416, 3.1416, -6.2832, 6.2832, -6.2832, 6.2832,
      -6.2832, 6.2832]
    controller: fotsmc_pid
    trajectory: sinusoid
    sinusoid:
      amplitude: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
      omega: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    fotsmc:
      second_tde: false
      K: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
      alpha: [0.08, 0.25, 0.2, 0.04, 0.04, 0.04]
      K1: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    pd:
      Kp: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
      Kd: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0]
    fotsmc_pid:
      K: [43.209163832035074, 43.209163832035074, 43.209163832035074, 43.209163832035074, 43.209163832035074,
        43.209163832035074]
      Kp: [10.926107012978292, 10.926107012978292, 10.926107012978292, 10.926107012978292, 10.926107012978292,
        10.926107012978292]
      Ki: [0.0020705717791860774, 0.0020705717791860774, 0.0020705717791860774, 0.0020705717791860774,
        0.0020705717791860774, 0.0020705717791860774]
      Kd: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      alpha: [0.43578055197068044, 0.5340654523985966, 0.20905750154605868, 0.06415990879572017, 0.0552751121152411,
        0.05119682644662652]
      gamma: 0.7307959432596434
      lam: 1.887675830301607
      K1: [8114.312981210703, 8114.312981210703, 8114.312981210703, 8114.312981210703, 8114.312981210703,
        8114.312981210703]
      phi: 6.451442437871734
      accel_source: backdiff
      second_tde: false
      fractional: rl
      integral_init: surface
      fractional_memory: bounded
/**/plant:
  ros__parameters:
    model: package://tde_control/models/ur5e.xml
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    effort_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    initial_position: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    friction: none
