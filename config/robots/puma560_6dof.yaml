# The whole PUMA 560, six joints, on the MuJoCo plant: models/puma560_6dof.xml, written from
# the published inertial parameters (Armstrong, Khatib, Burdick 1986; Corke and
# Armstrong-Helouvry 1994; the sources of every number are in the model file).
#   tde sim --params-file config/robots/puma560_6dof.yaml
#   tde demo --params-file config/robots/puma560_6dof.yaml
# One ROS 2 parameter file for both nodes: each reads its own section.
/**/plant:
  ros__parameters:
    model: package://tde_control/models/puma560_6dof.xml
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    # Maximum joint torques of AKB 1986 (N m), as docs/investigations.md quotes them.
    effort_limits: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
    initial_position: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]   # the sinusoid's offset: at rest on it
    friction: none     # stribeck adds eq. 11; give friction_b0 .. friction_psi2 one per joint
/**/controller:
  ros__parameters:
    joints: [joint1, joint2, joint3, joint4, joint5, joint6]
    # Commanded trajectories: a point outside these (rad, lower and upper per joint, from
    # the model file's joint ranges (Robotics Toolbox qlim)) is rejected (docs/trajectories.md).
    position_limits: [-2.7925, 2.7925,
                      -0.7854, 3.9270,
                      -3.9270, 0.7854,
                      -1.9199, 2.9671,
                      -1.7453, 1.7453,
                      -4.6426, 4.6426]
    controller: fotsmc_pid
    trajectory: sinusoid
    sinusoid:          # offset + amplitude sin(omega t + phase), per joint (rad, rad/s)
      amplitude: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
      omega: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    # Hand-set gains: Table 1's on every joint, alpha per joint inside the TDE bound of this
    # arm (tde robot check: the wrist's inertia is mostly its rotors' armature, ~0.17-0.19
    # kg m^2, so alpha 0.15 there). Tuned gains: docs/robots.md.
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
      Kp: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
      Kd: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0]
