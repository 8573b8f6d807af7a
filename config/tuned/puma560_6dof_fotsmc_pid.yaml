# fotsmc_pid tuned by `tde tune` (trial 686 of 960, cmaes, seed 20): cost 5.1341e-05 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/puma560_6dof_fotsmc_pid.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    position_limits: [-2.7925, 2.7925, -0.7854, 3.927, -3.927, 0.7854, -1.9199, 2.9671, -1.7453, 1.7453,
      -4.6426, 4.6426]
    controller: fotsmc_pid
    trajectory: sinusoid
    sinusoid:
      amplitude: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
      omega: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    fotsmc:
      K: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
      alpha: [0.77, 0.77, 0.5, 0.15, 0.15, 0.15]
      K1: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    pd:
      Kp: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
      Kd: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0]
    fotsmc_pid:
      K: [33.82176762847104, 33.82176762847104, 33.82176762847104, 33.82176762847104, 33.82176762847104,
        33.82176762847104]
      Kp: [65.48681682095668, 65.48681682095668, 65.48681682095668, 65.48681682095668, 65.48681682095668,
        65.48681682095668]
      Ki: [0.01701096512299674, 0.01701096512299674, 0.01701096512299674, 0.01701096512299674, 0.01701096512299674,
        0.01701096512299674]
      Kd: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      alpha: [1.5650833162140694, 1.1990069149424172, 0.8566434752010446, 0.0797704171998128, 0.08020704918312685,
        0.07791131961325919]
      gamma: 0.872457719652482
      lam: 1.7755931249734096
      K1: [863.068821479409, 863.068821479409, 863.068821479409, 863.068821479409, 863.068821479409, 863.068821479409]
      phi: 0.742291949308475
      accel_source: backdiff
      second_tde: false
      fractional: rl
      integral_init: surface
      fractional_memory: bounded
/**/plant:
  ros__parameters:
    model: package://tde_control/models/puma560_6dof.xml
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    effort_limits: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
    initial_position: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    friction: none
