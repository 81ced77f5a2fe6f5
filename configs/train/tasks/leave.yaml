# Leave from the boundary (the thesis's extraction experiment, Section 6.3.3, as a learning
# task): the learner stands on a boundary site of a settled formation (4-8 robots with it)
# and must get beyond every robot's neighbor_range without touching anyone, disturbing the
# others as little as possible. 2 s are simulated after it is out, so that incumbents still
# following it count. The comparison is the scripted exit (0.4 m/s away from the centroid of
# what its scan sees, as in configs/thesis/extraction.yaml).
name: leave
description: The learner stands on the boundary of a settled formation and leaves it without contact.
kind: leave
learner: nexus_1
incumbents: [3, 7]
start: {mode: boundary}
noise_level: [0.0, 1.0]
max_time: 20.0
end_on_collision: true
success: {settle: 2.0}
observation: {history: 1, last_action: true}
others: {name: thesis}
