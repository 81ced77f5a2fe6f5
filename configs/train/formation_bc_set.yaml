# The object-set variant of formation_bc.yaml (network.extractor: object_set): behaviour cloning with DAgger from the thesis controller (baselines/learned/imitation.py):
# the shared policy of configs/train/formation.yaml, but it sees each object's range too
# (objects_range), a normalised action of 1 is the controller's saturation speed (0.2 m/s),
# and it learns by regression on the controller's commands at the states it visits itself.
# No PPO step: total_timesteps is the imitation budget (rounds x samples_per_round rows).
name: formation_bc_set
description: Shared policy cloned from the thesis controller with DAgger (4 rounds x 150k rows, 40 epochs each), a per-object MLP summed over objects (object_set) then [64], objects with ranges, action scale 0.2 m/s.
task: formation
scenario: train/scenarios/churn_train.yaml
num_worlds: 8
observation: {encoding: objects_range, objects: 6}
action: {scale: 0.2}
imitation:
  rounds: 4
  samples_per_round: 150000
  beta: 0.5
  epochs: 40
  batch_size: 1024
  learning_rate: 3.0e-3
network: {net_arch: [64], activation: tanh, log_std_init: -3.0, extractor: object_set, object_layers: [64, 64]}
normalize: {observations: false, rewards: true, clip_obs: 10.0}
total_timesteps: 600000
seed: 0
torch_threads: 1
evaluation:
  every: 150000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds: [10000, 10003]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 150000, keep: 2}
