# Parameters of the `controller` node, and the single source of gains for the in-process
# simulator (`tde sim`, `tde paper`). Values are the paper's Table 1 unless a comment says why not.
# Diagonal gains are lists with one value per joint (joint1, joint2, joint3). Floats are written
# with a decimal point: ROS 2 types `100` as an integer and rejects it for a double parameter.
controller:
  ros__parameters:
    controller: fotsmc_pid          # the law: fotsmc_pid | fotsmc | afontsmc | pd

    fotsmc_pid:                     # proposed law, paper eqs. 16, 22, 26-31 (DESIGN.md 3.3)
      K: [30.0, 30.0, 30.0]         # terminal surface gain, eq. 16
      Kp: [0.2, 0.2, 0.2]           # PID surface gains, eq. 22
      Ki: [0.2, 0.2, 0.2]
      Kd: [0.2, 0.2, 0.2]
      alpha: [0.77, 0.77, 0.77]     # TDE gain, eq. 13 (kg m^2)
      gamma: 0.9                    # fractional order of the PID surface, eq. 22
      lam: 1.9                      # terminal exponent lambda, eq. 16
      K1: [100.0, 100.0, 100.0]     # switching gain, eq. 31
      phi: 1.0                      # tanh width replacing sgn (not given in the paper)
      accel_source: backdiff        # paper: soed (eq. 33); it destabilises the TDE (DESIGN.md 3.7)
      accel_cutoff_hz: 100.0        # accel_source filtered only (docs/sensing.md)
      second_tde: true              # the extrapolating TDE of eq. 31
      fractional: rl                # Riemann-Liouville (paper eqs. 4-5) | caputo
      integral_init: zero           # I_int(0) = 0 | surface: I_int(0) = -e(0)/K, so S(0) = 0
      fractional_memory: bounded    # GL memory: bounded (O(1) per step) | full (O(k), the reference)

    fotsmc:                         # baseline without PID (DESIGN.md 3.4); Table 1: K, gamma
      K: [200.0, 200.0, 200.0]
      gamma: 0.1
      alpha: [0.77, 0.77, 0.77]     # not in Table 1 for FOTSMC: shared with FOTSMC-PID
      lam: 1.9
      K1: [100.0, 100.0, 100.0]
      phi: 1.0
      accel_source: backdiff
      accel_cutoff_hz: 100.0
      second_tde: true
      fractional: rl
      fractional_memory: bounded    # GL memory: bounded (O(1) per step) | full (O(k), the reference)

    afontsmc:                       # RECONSTRUCTION of ref. [31] (DESIGN.md 3.5, docs/afontsmc.md)
      k1: [50.0, 50.0, 50.0]        # Table 1
      k2: [10.0, 10.0, 10.0]        # Table 1
      K: [10.0, 10.0, 10.0]         # Table 1: adaptation rate of khat
      order: 0.1                    # Table 1 "alpha": a fractional order, not the TDE gain
      gm: 1.5                       # not in Table 1; nonsingular (>= 1); 0.5 chatters (kN m)
      phi: 1.0                      # not in Table 1; tanh width
      fractional: rl                # surface s: rl removes e(0); caputo leaves it on s = 0
      fractional_torque: caputo     # torque: caputo avoids the 1e5 N m t^(-1-a) start-up term
      fractional_memory: bounded    # GL memory: bounded (O(1) per step) | full (O(k), the reference)

    pd:                             # trivial PD baseline of the loop benchmarks (not in the paper)
      Kp: [400.0, 400.0, 400.0]
      Kd: [40.0, 40.0, 40.0]
