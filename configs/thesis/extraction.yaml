# Extraction of a robot (thesis Section 6.3.3, Fig. 19-20).
# Four robots (the basic_4 rhombus) settle for 30 s; then nexus_2 is driven away from the
# centroid of the robots it sees at 0.4 m/s (twice the controller's 0.2 m/s saturation) until
# its scan shows no robot within 1.2 m, and is removed.
# The thesis reports: 1 and 3 follow briefly, the triangle 1-3-4 re-settles, 4 barely moves.
name: extraction
description: Four robots settle, then one is driven out faster than its neighbours can follow.
reproduces: "Fig. 19-20 (Section 6.3.3, extraction): 1 and 3 follow briefly, 4 barely moves"
seed: 0
world: {max_time: 60.0}
formation: {distance: 0.8, neighbor_range: 1.2}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_2, position: [-0.15, 0.65]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
events:
  - {type: exit, time: 30.0, name: nexus_2, speed: 0.4, timeout: 30.0}
policy: {name: thesis, learner: nexus_2}  # --policy MODEL@learner+thesis: the model drives nexus_2
