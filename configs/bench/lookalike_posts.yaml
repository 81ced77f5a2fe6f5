# Probes perception: two static posts of the masts' radius stand near the formation; the LIDAR
# cannot tell them from robots, so a controller that takes every object for a neighbour is pulled.
name: lookalike_posts
description: Four robots beside two mast-sized posts (0.05 m) the LIDAR sees as robots.
world:
  max_time: 40.0
  obstacles:
    - {type: circle, center: [1.3, 0.4], radius: 0.05}
    - {type: circle, center: [-0.9, -1.2], radius: 0.05}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_2, position: [-0.15, 0.65]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
