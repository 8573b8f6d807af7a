# fotsmc tuned by `tde tune` (trial 954 of 960, cmaes, seed 20): cost 5.66407e-05 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/puma560_6dof_fotsmc.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    position_limits: [-2.7925, 2.7925, -0.7854, 3.927, -3.927, 0.7854, -1.9199, 2.9671, -1.7453, 1.7453,
      -4.6426, 4.6426]
    controller: fotsmc
    trajectory: sinusoid
    sinusoid:
      amplitude: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
      omega: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    fotsmc_pid:
      K: [30.0, 30.0, 30.0, 30.0, 30.0, 30.0]
      Kp: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      Ki: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      Kd: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      alpha: [0.77, 0.77, 0.5, 0.15, 0.15, 0.15]
      K1: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    pd:
      Kp: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
      Kd: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0]
    fotsmc:
      K: [214.8362693345572, 214.8362693345572, 214.8362693345572, 214.8362693345572, 214.8362693345572,
        214.8362693345572]
      gamma: 0.013292132137456884
      alpha: [0.6071285206395742, 1.0032643958683027, 0.25385061029110845, 0.04750338302855729, 0.03424933515027486,
        0.046184480693778396]
      lam: 1.0797194814298128
      K1: [589.2658635143234, 589.2658635143234, 589.2658635143234, 589.2658635143234, 589.2658635143234,
        589.2658635143234]
      phi: 0.22470584726839068
      accel_source: backdiff
      second_tde: false
      fractional: rl
      fractional_memory: bounded
/**/plant:
  ros__parameters:
    model: package://tde_control/models/puma560_6dof.xml
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    effort_limits: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
    initial_position: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    friction: none
