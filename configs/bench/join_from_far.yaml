# Probes joining from outside sensing range: the newcomer appears 3.5 m from the formation,
# far beyond neighbor_range (1.2 m), and must find it from its own scan.
name: join_from_far
description: A robot appears 3.5 m from a settled triangle at t = 10 s and approaches.
world: {max_time: 60.0}
agents:
  lattice: {n: 3}
events:
  - {type: spawn, time: 10.0, name: nexus_4, position: [0.3, 3.8], approach: {speed: 0.3}}
policy: {name: thesis, learner: nexus_4}  # --policy MODEL@learner+thesis: the model drives the newcomer once its approach ends
