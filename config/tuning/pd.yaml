# Tuning of the PD baseline with the spec, scenarios and budget of
# config/tuning/fotsmc_pid.yaml (issue 15, tuned against tuned; docs/tuning.md).
#   .venv/bin/tde tune config/tuning/pd.yaml --out runs/tune_pd
controller: pd
duration: 20.0
free:
  Kp: [1.0, 100000.0, log, per_joint]
  Kd: [0.1, 10000.0, log, per_joint]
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
