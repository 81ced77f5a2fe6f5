# Held-out evaluation episodes of the shared formation policy: the training episodes' rules over
# 60 s, so that the last 10 s (the steady-state window) follow the last event by at least 15 s.
name: churn_eval
description: Evaluation episodes; 5 jittered robots, up to 7 random joins and 2 exits between 3 and 45 s, 60 s.
# A robot with no true neighbour pays no edge error: the isolation term (per missing neighbour
# below 2) keeps the learner from scattering the formation to escape it.
task: {isolation_weight: 0.1, min_neighbors: 2}
world: {max_time: 60.0}
agents:
  lattice: {n: 5, jitter: 0.1}
events:
  - type: random
    join_rate: 0.2
    leave_rate: 0.06
    max_joins: 7
    max_leaves: 2
    start: 3.0
    stop: 45.0
    join_mode: lattice
    leave_mode: exit
