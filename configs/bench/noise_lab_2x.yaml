# Probes sensor noise: the thesis's four-robot start with twice the lab noise level.
name: noise_lab_2x
description: Four robots settle with twice the lab noise level.
world: {max_time: 40.0}
lidar: {noise_rel: 0.02, noise_std: 0.004, dropout: 0.04, bearing_std: 0.007}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_2, position: [-0.15, 0.65]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
