# Tuning of the FOTSMC baseline with the spec, scenarios and budget of
# config/tuning/fotsmc_pid.yaml (issue 15, tuned against tuned; docs/tuning.md).
#   .venv/bin/tde tune config/tuning/fotsmc.yaml --out runs/tune_fotsmc
controller: fotsmc
duration: 20.0
set:
  accel_source: backdiff
  second_tde: false
  fractional: rl
free:
  K: [1.0, 1000.0, log, per_joint]
  K1: [1.0, 10000.0, log, per_joint]
  alpha: [0.1, 2.0, log, per_joint]    # TDE stable for alpha < 2 lambda_min(M) = 2.17 kg m^2
  phi: [0.001, 10.0, log]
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
