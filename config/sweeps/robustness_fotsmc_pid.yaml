# Robustness of FOTSMC-PID with the paper's Table 1 gains (issue 13): the unknown payload at the
# wrist centre (0 to the PUMA 560's rated 2.5 kg), friction from half to twice the paper's Case 2
# (eq. 11 levels b0, b1, b2) and measurement noise, under the drive limits of the real arm.
# 10 x 10 grid points x 10 noise draws = 1,000 runs of 20 s.
#   .venv/bin/tde sweep config/sweeps/robustness_fotsmc_pid.yaml --out runs/robustness
controller: fotsmc_pid
duration: 20.0
set:
  friction: stribeck
  effort_limits: [97.6, 186.4, 89.4]
grid:
  payload: [0.0, 0.278, 0.556, 0.833, 1.111, 1.389, 1.667, 1.944, 2.222, 2.5]
  friction_scale: [0.5, 0.667, 0.833, 1.0, 1.167, 1.333, 1.5, 1.667, 1.833, 2.0]
random:
  n: 10
  seed: 560
  noise_sd_q: {uniform: [0.0, 1.0e-4]}
  noise_sd_qd: {uniform: [0.0, 1.0e-3]}
