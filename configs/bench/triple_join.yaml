# Probes simultaneous additions: three robots appear on three sides of a settled hexagon at the
# same time and drive in; the thesis only ever added one robot.
name: triple_join
description: Three robots approach a settled hexagon of seven from three sides at t = 15 s.
world: {max_time: 60.0}
agents:
  lattice: {n: 7}
events:
  - {type: spawn, time: 15.0, name: nexus_8, position: [2.6, 0.0], approach: {speed: 0.3}}
  - {type: spawn, time: 15.0, name: nexus_9, position: [-1.3, 2.25], approach: {speed: 0.3}}
  - {type: spawn, time: 15.0, name: nexus_10, position: [-1.3, -2.25], approach: {speed: 0.3}}
policy: {name: thesis, learner: nexus_8}  # --policy MODEL@learner+thesis: the model drives nexus_8 once it has arrived
