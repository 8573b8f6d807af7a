# MoveIt 2 (moveit_simple_controller_manager) for puma560_3dof.yaml: the tde_control controller
# node serves FollowJointTrajectory at /controller/follow_joint_trajectory (docs/moveit.md).
# Put it in your MoveIt config package's config/moveit_controllers.yaml, or load it
# beside it; with a namespace (-r __ns:=/left) the controller name is left/controller.
moveit_controller_manager: moveit_simple_controller_manager/MoveItSimpleControllerManager
moveit_simple_controller_manager:
  controller_names:
    - controller
  controller:
    type: FollowJointTrajectory
    action_ns: follow_joint_trajectory
    default: true
    joints:
      - joint1
      - joint2
      - joint3
