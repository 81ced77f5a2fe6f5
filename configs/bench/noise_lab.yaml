# Probes sensor noise: the thesis's four-robot start with the thesis's lab noise level.
name: noise_lab
description: Four robots settle with the thesis's lab noise level.
world: {max_time: 40.0}
lidar: {noise_rel: 0.01, noise_std: 0.002, dropout: 0.02, bearing_std: 0.0035}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_2, position: [-0.15, 0.65]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
