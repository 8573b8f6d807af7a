# Sensor profiles (sim_plant/sensor.py, docs/sensing.md): what the controller measures of the
# arm. Chosen by the plant parameter `sensor`, `tde sim --sensor` / `tde demo --sensor`, and
# `sensor:` in robot files, sweeps and tunings. Keys: encoder_resolution (rad per count at the
# joint; one number or one per joint), velocity_source (true | difference | filtered),
# velocity_cutoff_hz (filtered only), sensor_delay_steps. Gaussian noise is noise_sd, apart.

ideal: {}            # the plant's q and q' themselves (every result before issue 32)

encoder_1e-4:        # an incremental motor encoder behind a gear: 2 pi / (1024 counts x 60:1)
  encoder_resolution: 1.0e-4     # = 1.02e-4 rad at the joint, rounded (issue 32's measurement)
  velocity_source: difference    # the drive differences the counts, as most drives report

encoder_1e-4_filtered:  # the same counts, the drive's velocity low-passed at 100 Hz
  encoder_resolution: 1.0e-4
  velocity_source: filtered
  velocity_cutoff_hz: 100.0

absolute_17bit:      # a 17-bit absolute encoder on the joint (output) side: 2 pi / 2^17
  encoder_resolution: 4.794e-5   # rad
  velocity_source: difference

encoder_1e-5:        # a 1024-line quadrature motor encoder (4096 counts) behind a 160:1
  encoder_resolution: 1.0e-5     # harmonic drive: 2 pi / (4096 x 160) = 9.6e-6 rad, rounded
  velocity_source: difference
