"""sim_plant: the simulated 3-DOF PUMA 560 (model, friction, disturbances, RK4 simulator).

numpy, and numba for the PUMA 560's kernels (``tde_control.compiled``); imports no rclpy (only
``sim_plant.nodes`` does).
"""

__all__: list[str] = []
