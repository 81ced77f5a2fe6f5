# Probes sensor noise: the thesis's four-robot start with ideal LIDAR (every noise field 0).
name: noise_ideal
description: Four robots settle with ideal LIDAR (every noise field 0).
world: {max_time: 40.0}
lidar: {}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_2, position: [-0.15, 0.65]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
