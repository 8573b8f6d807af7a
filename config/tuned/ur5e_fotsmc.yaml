# fotsmc tuned by `tde tune` (trial 936 of 960, cmaes, seed 20): cost 3.79351e-05 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/ur5e_fotsmc.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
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
      K: [128.7840616056212, 128.7840616056212, 128.7840616056212, 128.7840616056212, 128.7840616056212,
        128.7840616056212]
      gamma: 0.05873260476169315
      alpha: [0.2734391879457279, 0.35634467961719024, 0.1349577614113352, 0.03143418188596467, 0.028890410991018425,
        0.03176286329524815]
      lam: 1.1812646203352906
      K1: [7582.508219586109, 7582.508219586109, 7582.508219586109, 7582.508219586109, 7582.508219586109,
        7582.508219586109]
      phi: 2.617297157024232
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
