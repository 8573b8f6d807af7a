# fotsmc_pid tuned by `tde tune` (trial 946 of 960, cmaes, seed 20): cost 3.40454e-05 rad (worst rms_sum over no_friction)
# Load with: controller --ros-args --params-file config/tuned/ur5e_fotsmc_pid.yaml
# Its plant section is the first scenario's (no_friction): tde sim/demo --params-file on this file reproduce it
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
      K: [39.07371348406726, 39.07371348406726, 39.07371348406726, 39.07371348406726, 39.07371348406726,
        39.07371348406726]
      Kp: [3.943005842522333, 3.943005842522333, 3.943005842522333, 3.943005842522333, 3.943005842522333,
        3.943005842522333]
      Ki: [92.07559218297389, 92.07559218297389, 92.07559218297389, 92.07559218297389, 92.07559218297389,
        92.07559218297389]
      Kd: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      alpha: [0.26406313444736146, 0.2891767587884005, 0.1734069202940646, 0.025207281736353566, 0.029736325087104012,
        0.06324799250612145]
      gamma: 0.5748478388226314
      lam: 1.4761532845959169
      K1: [2429.70879554782, 2429.70879554782, 2429.70879554782, 2429.70879554782, 2429.70879554782, 2429.70879554782]
      phi: 0.8039633006795205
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
