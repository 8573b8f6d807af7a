# FOTSMC-PID tuned by `tde tune config/tuning/fotsmc_pid.yaml --out runs/tune_fotsmc_pid` (issue 15;
# docs/tuning.md): CMA-ES, 3,840 trials, seed 15, 17.3 min on two cores. Under Stribeck friction
# and the PUMA 560 drive limits 97.6 / 186.4 / 89.4 N m applied by the plant (the applied torque
# fed back to the TDE), 20 s of the paper's trajectory: whole-run RMS sum 0.03782 rad (Table 1's
# gains: 0.05199), second half 9.59e-4 rad, |command| <= 0.37 x the limits after 0.5 s.
# Load with: controller --ros-args --params-file config/tuned/fotsmc_pid.yaml
#            tde sim --params-file config/tuned/fotsmc_pid.yaml (0.03782 rad, the tuner's number)
#            tde demo --params-file config/tuned/fotsmc_pid.yaml
# The plant section is the tuning's scenario (as tde tune writes it now): friction and drive
# limits, read by the plant node and by tde sim/demo --params-file.
# (2026-12-22, issue 31: sections keyed /**/ to apply in any namespace, and the robot file's other controller keys added; the gains are the tuning's)
/**/controller:
  ros__parameters:
    controller: fotsmc_pid
    fotsmc_pid:
      K: [25.22293869696514, 67.75164245587102, 17.45732492232388]
      Kp: [0.011374314683782102, 0.4979348897303268, 6.354627779034823]
      Ki: [0.0032955846724912444, 0.11475150680825863, 0.272353166864791]
      Kd: [0.2, 0.2, 0.2]
      alpha: [0.5246614621322462, 1.0395229860113937, 0.23955168854616105]
      gamma: 0.6830973144864353
      lam: 1.0498304734889727
      K1: [182.05198912698603, 129.0661305982852, 278.17379863877807]
      phi: 0.22511374238812049
      accel_source: backdiff
      second_tde: false
      fractional: rl
      integral_init: surface
      fractional_memory: bounded
/**/plant:
  ros__parameters:
    friction: stribeck
    effort_limits: [97.6, 186.4, 89.4]
