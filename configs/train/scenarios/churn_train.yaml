# Training episodes of the shared formation policy (configs/train/formation.yaml): a jittered
# lattice of 5 robots, then random joins on free lattice slots (up to 7 more) and random exits
# (up to 2), so that 3 to 12 robots are under the policy over an episode.
name: churn_train
description: Shared-policy training episodes; 5 jittered robots, up to 7 random joins and 2 exits in 40 s.
# A robot with no true neighbour pays no edge error: the isolation term (per missing neighbour
# below 2) keeps the learner from scattering the formation to escape it.
task: {isolation_weight: 0.1, min_neighbors: 2}
world: {max_time: 40.0}
agents:
  lattice: {n: 5, jitter: 0.1}
events:
  - type: random
    join_rate: 0.2
    leave_rate: 0.06
    max_joins: 7
    max_leaves: 2
    start: 3.0
    stop: 35.0
    join_mode: lattice
    leave_mode: exit
