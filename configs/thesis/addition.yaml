# Addition of a robot (thesis Section 6.3.3, Fig. 16-18).
# nexus_1, nexus_3 and nexus_4 settle as a triangle for 30 s; then nexus_2 appears within
# range of nexus_1 and nexus_3, about 0.18 m off its lattice slot, and the formation takes it in.
# The thesis reports: a spike in the errors of 1 and 3, then a new equilibrium with 5 edges.
# Layout as basic_4 (rhombus of two triangles, 0.85 m centre distance, rotated 15 deg).
name: addition
description: A triangle settles, then a fourth robot appears next to two of its robots and joins.
reproduces: "Fig. 16-18 (Section 6.3.3, addition): spike on 1 and 3, new equilibrium with 5 edges"
seed: 0
world: {max_time: 60.0}
formation: {distance: 0.8, neighbor_range: 1.2}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
events:
  - {type: spawn, time: 30.0, name: nexus_2, position: [-0.30, 0.86]}
policy: {name: thesis, learner: nexus_2}  # --policy MODEL@learner+thesis: the model drives nexus_2
