# Probes extraction from the middle: the centre robot of a hexagon of seven drives out through
# its neighbours, who must let it pass and close the hole (the thesis extracted a boundary robot).
name: interior_leave
description: The centre robot of a settled hexagon of seven exits at t = 15 s.
world: {max_time: 60.0}
agents:
  lattice: {n: 7, jitter: 0.05}  # not exactly symmetric, or the exit rule (away from what it sees) finds no way out
events:
  - {type: exit, time: 15.0, name: nexus_1, speed: 0.3, timeout: 30.0}
