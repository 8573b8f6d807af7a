# A move of the 3-DOF PUMA (docs/trajectories.md): from wherever the controller's reference is,
# through a waypoint to a pose above the table, at rest. Cubic segments (positions and
# velocities). Send it to a running controller:  tde send-trajectory config/trajectories/pick.yaml
# or run it in process:  tde sim --trajectory-file config/trajectories/pick.yaml --duration 5
joint_names: [joint1, joint2, joint3]
points:
  - time_from_start: 1.5
    positions: [0.4, 0.2, 0.3]
    velocities: [0.2, 0.1, 0.0]
  - time_from_start: 3.0
    positions: [0.6, 0.3, 0.5]
    velocities: [0.0, 0.0, 0.0]
