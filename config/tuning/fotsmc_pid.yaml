# Tuning of FOTSMC-PID under the setting a real arm imposes (issue 15): Stribeck friction (the
# paper's Case 2), the PUMA 560's drive limits applied by the plant, the applied torque fed back
# to the TDE, the paper's 20 s trajectory and initial state. The structural choices are those of
# the recommended configuration (docs/investigations.md section 5); every gain is free per joint.
#   .venv/bin/tde tune config/tuning/fotsmc_pid.yaml --out runs/tune_fotsmc_pid
# The result is committed as config/tuned/fotsmc_pid.yaml (docs/tuning.md).
controller: fotsmc_pid
duration: 20.0
set:
  accel_source: backdiff
  second_tde: false
  fractional: rl
  integral_init: surface
free:
  K: [1.0, 1000.0, log, per_joint]
  Kp: [0.01, 100.0, log, per_joint]
  Ki: [0.001, 100.0, log, per_joint]
  K1: [1.0, 10000.0, log, per_joint]
  alpha: [0.1, 2.0, log, per_joint]    # TDE stable for alpha < 2 lambda_min(M) = 2.17 kg m^2
  phi: [0.001, 10.0, log]              # Kd stays 0.2: scaling Kp, Ki, Kd together is phi
  lam: [1.01, 1.99]
  gamma: [0.01, 0.99]
scenarios:
  - {name: stribeck, friction: stribeck, effort_limits: [97.6, 186.4, 89.4]}
report_scenarios:
  - {name: no_friction, friction: none, effort_limits: [97.6, 186.4, 89.4]}
  - {name: payload_2.5kg, friction: stribeck, payload: 2.5, effort_limits: [97.6, 186.4, 89.4]}
cost: worst
metric: rms_sum
constraints:
  torque_within_limits: true
  chattering_index_max: 0.5
sampler: cmaes
population: 128
trials: 3840            # 30 generations: ~7 min on two cores (FOTSMC-PID, docs/tuning.md)
seed: 15
