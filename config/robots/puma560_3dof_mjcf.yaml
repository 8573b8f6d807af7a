# The paper's 3-DOF PUMA 560 as an MJCF (models/puma560_3dof.xml: AKB's own link table, the
# wrist welded to link 3, AKB's drive-train inertias as armature) under MuJoCo, in place of the
# built-in explicit model; everything else as config/robots/puma560_3dof.yaml. The two plants
# differ by a few per cent of inertia where AKB's table 5 and link table disagree
# (docs/puma560_mjcf.md); the paper's run tracks alike on both.
#   tde sim --params-file config/robots/puma560_3dof_mjcf.yaml
#   tde demo --params-file config/robots/puma560_3dof_mjcf.yaml
/**/plant:
  ros__parameters:
    model: package://tde_control/models/puma560_3dof.xml
    joints: [joint1, joint2, joint3]
    initial_position: [0.1, 0.05, 0.1]  # paper section 6 (the file's default is q = 0)
    friction: stribeck                  # paper Case 2 (eq. 11); none = Case 1
/**/controller:
  ros__parameters:
    joints: [joint1, joint2, joint3]
    controller: fotsmc_pid
    trajectory: paper                   # paper section 6
    fotsmc_pid:                         # Table 1 (the rest from config/controllers.yaml)
      K: [30.0, 30.0, 30.0]
      Kp: [0.2, 0.2, 0.2]
      Ki: [0.2, 0.2, 0.2]
      Kd: [0.2, 0.2, 0.2]
      alpha: [0.77, 0.77, 0.77]
      K1: [100.0, 100.0, 100.0]
