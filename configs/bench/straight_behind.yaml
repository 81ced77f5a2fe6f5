# Probes the scan's reference point: ray 0 points straight back, and nexus_2 stands exactly
# there behind nexus_1 (its bearing is -pi, the seam of the scan's index).
name: straight_behind
description: A robot placed exactly behind another (bearing -pi, ray 0) in a triangle.
world: {max_time: 40.0}
agents:
  - {name: nexus_1, position: [0.0, 0.0]}
  - {name: nexus_2, position: [-0.85, 0.0]}
  - {name: nexus_3, position: [-0.42, 0.74]}
