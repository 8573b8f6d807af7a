# pd tuned by `tde tune` (trial 921 of 960, cmaes, seed 20): cost 0.000469027 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/puma560_6dof_pd.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    position_limits: [-2.7925, 2.7925, -0.7854, 3.927, -3.927, 0.7854, -1.9199, 2.9671, -1.7453, 1.7453,
      -4.6426, 4.6426]
    controller: pd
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
    fotsmc:
      K: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
      alpha: [0.77, 0.77, 0.5, 0.15, 0.15, 0.15]
      K1: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    pd:
      Kp: [14981.551627329494, 98207.29550077394, 66650.2744827318, 44370.519381905804, 20022.71481114734,
        4414.146431231594]
      Kd: [2123.77274112632, 847.9685284674605, 79.39988507821529, 225.2048028159467, 184.48888156190324,
        54.07412220884115]
/**/plant:
  ros__parameters:
    model: package://tde_control/models/puma560_6dof.xml
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    effort_limits: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
    initial_position: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    friction: none
