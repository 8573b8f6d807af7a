# Tuning of the AFONTSMC reconstruction (docs/afontsmc.md) with the spec, scenarios and budget
# of config/tuning/fotsmc_pid.yaml (issue 15, tuned against tuned; docs/tuning.md). It is
# model-based (the rigid PUMA 560 model without friction), so it has no TDE gain.
#   .venv/bin/tde tune config/tuning/afontsmc.yaml --out runs/tune_afontsmc
controller: afontsmc
duration: 20.0
set:
  fractional: rl
  fractional_torque: caputo
free:
  k1: [0.1, 1000.0, log, per_joint]
  k2: [0.1, 1000.0, log, per_joint]
  K: [0.1, 10000.0, log, per_joint]    # adaptation rate of khat
  order: [0.01, 0.99]
  gm: [1.0, 1.99]                      # nonsingular exponents only (docs/afontsmc.md)
  phi: [0.001, 10.0, log]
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
