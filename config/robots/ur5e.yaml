# Universal Robots UR5e, six joints, on the MuJoCo plant: models/ur5e.xml, written from UR's
# published DH parameters, masses and centres of mass (inertias from MuJoCo Menagerie; the
# sources of every number are in the model file).
#   tde sim --params-file config/robots/ur5e.yaml
#   tde demo --params-file config/robots/ur5e.yaml
# One ROS 2 parameter file for both nodes: each reads its own section (/** : in any namespace).
/**/plant:
  ros__parameters:
    model: package://tde_control/models/ur5e.xml
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
             wrist_2_joint, wrist_3_joint]
    effort_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]   # UR5e max joint torques (UR)
    initial_position: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]   # the sinusoid's offset, at rest
    friction: none
/**/controller:
  ros__parameters:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
             wrist_2_joint, wrist_3_joint]
    # Commanded trajectories: a point outside these (rad, lower and upper per joint, from
    # the model file's joint ranges (UR: +-360 deg, elbow +-180)) is rejected (docs/trajectories.md).
    position_limits: [-6.2832, 6.2832,
                      -6.2832, 6.2832,
                      -3.1416, 3.1416,
                      -6.2832, 6.2832,
                      -6.2832, 6.2832,
                      -6.2832, 6.2832]
    controller: fotsmc_pid
    trajectory: sinusoid
    sinusoid:
      amplitude: [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
      omega: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    # Hand-set gains: Table 1's on every joint, alpha per joint inside the TDE bound of this
    # arm (tde robot check config/robots/ur5e.yaml: whole-arm margin 1.1 with the plain TDE).
    # The plain TDE (second_tde: false): the extrapolating one made every arm joint chatter
    # bang-bang at its 150 N m limit (chattering index 20.9 N m per sample on shoulder_pan,
    # RMS 1.7e-2 rad; plain: 1.7e-4 N m per sample, RMS 2.4e-4 rad; tde sim, 20 s).
    # Tuned gains: docs/robots.md.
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
      Kp: [400.0, 400.0, 400.0, 50.0, 50.0, 50.0]
      Kd: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0]
