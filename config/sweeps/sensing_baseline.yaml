# Issue 32's measurement, redone by the engine: FOTSMC-PID with the plain TDE and Table 1's
# gains otherwise, the 3-DOF PUMA 560 under Stribeck friction and its drive limits, 10 s, under
# each sensor profile of config/sensors.yaml (docs/sensing.md). 5 runs.
#   .venv/bin/tde sweep config/sweeps/sensing_baseline.yaml --out runs/sensing_baseline
controller: fotsmc_pid
duration: 10.0
set:
  second_tde: false
  friction: stribeck
  effort_limits: [97.6, 186.4, 89.4]
grid:
  sensor: [ideal, encoder_1e-4, encoder_1e-4_filtered, absolute_17bit, encoder_1e-5]
