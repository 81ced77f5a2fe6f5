# Join from nearby (the thesis's addition experiment, Section 6.3.3, as a learning task).
# A settled formation of 3-7 incumbents (exact lattice, thesis controller); the learner
# appears 0.1-0.4 m off a free slot next to two of them, inside their sensing range, and must
# take the slot while the incumbents move as little as possible.
name: join_near
description: The learner appears 0.1-0.4 m off a free slot of a settled formation and joins it.
kind: join
learner: nexus_1
incumbents: [3, 7]
start: {mode: near, offset: [0.1, 0.4]}
noise_level: [0.0, 1.0]
max_time: 20.0
success: {tolerance: 0.05, hold: 3.0, min_neighbors: 2, settle: 0.0}
observation: {history: 1, last_action: true}
others: {name: thesis}
