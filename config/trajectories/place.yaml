# The return move (docs/trajectories.md); sent while pick.yaml is running it replaces it
# mid-motion, starting from the current desired state (no jump in position, velocity or
# acceleration). Positions only: linear segments, after a quintic blend into the first point.
joint_names: [joint1, joint2, joint3]
points:
  - time_from_start: 1.0
    positions: [0.2, 0.1, 0.2]
  - time_from_start: 2.5
    positions: [0.1, 0.05, 0.1]
