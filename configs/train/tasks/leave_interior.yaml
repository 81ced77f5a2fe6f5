# Leave from the interior: the learner is the centre of a hexagon (6 neighbours) in a
# settled formation of 7-10 robots with it, and must slip out between two neighbours (a
# 0.45 m gap between bodies for its 0.4 m body) without contact.
name: leave_interior
description: The learner stands in the interior of a settled formation and leaves it without contact.
kind: leave
learner: nexus_1
incumbents: [6, 9]
start: {mode: interior}
noise_level: [0.0, 1.0]
max_time: 20.0
end_on_collision: true
success: {settle: 2.0}
observation: {history: 1, last_action: true}
others: {name: thesis}
