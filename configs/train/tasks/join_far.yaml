# Join from afar: the learner starts 2-5 m (centre distance to the nearest incumbent) from a
# settled formation of 3-7 robots, outside every robot's neighbor_range (1.2 m). It must find
# the formation in its scan, approach and join. The thesis controller sees no neighbour from
# there and does not move at all (success 0 %).
name: join_far
description: The learner starts 2-5 m from a settled formation, outside sensing range, and joins it.
kind: join
learner: nexus_1
incumbents: [3, 7]
start: {mode: far, distance: [2.0, 5.0]}
noise_level: [0.0, 1.0]
max_time: 30.0
success: {tolerance: 0.05, hold: 3.0, min_neighbors: 2, settle: 0.0}
observation: {history: 1, last_action: true}
others: {name: thesis}
