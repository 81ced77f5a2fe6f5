# Resolved train config of the run in runs/formation_dagger_mappo (task inline, overrides applied).
# Train it again: formation-env train --config runs/formation_dagger_mappo/config.yaml --out DIR
name: formation_dagger_mappo
description: MaskedPPO from the DAgger shared policy (init_from) through the thesis's
  anti-shake rule, exploring at 0.074 m/s, centralised state critic, speed term 0.25
  |a|, root error term, critic warm-up 300k rows, 1.5M rows.
algorithm: masked_ppo
hyperparameters:
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  learning_rate: 5.0e-05
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
network:
  net_arch:
  - 256
  - 256
  activation: tanh
  log_std_init: -1.0
  extractor: flatten
  object_layers:
  - 64
  - 64
  critic: state
normalize:
  observations: true
  rewards: true
  clip_obs: 10.0
total_timesteps: 1500000
seed: 1
torch_threads: 1
action:
  scale: 0.2
  residual: none
  dead_zone: 0.02
  dead_zone_memory: 2
checkpoint:
  every: 500000
  keep: 2
imitation: null
init_from: results/train/formation_dagger/model.zip
critic_warmup: 300000
task: formation
scenario:
  name: churn_train
  description: Shared-policy training episodes; 5 jittered robots, up to 7 random
    joins and 2 exits in 40 s.
  reproduces: ''
  seed: 0
  world:
    control_dt: 0.1
    physics_substeps: 5
    max_time: 40.0
    arena: null
    obstacles: []
    heading: 0.0
  robot:
    body_radius: 0.2
    mast_radius: 0.05
    mass: 6.0
    max_speed: 0.6
    max_accel: 2.0
    max_force: null
    body_visible: false
    friction: 0.5
  lidar:
    rays: 360
    range_min: 0.15
    range_max: 12.0
    no_return: 0.0
    noise_std: 0.0
    noise_rel: 0.0
    dropout: 0.0
    resolution: 0.0
    bearing_std: 0.0
  formation:
    distance: 0.8
    neighbor_range: 1.2
  agents:
    lattice:
      n: 5
      spacing: null
      rotation_deg: 15.0
      origin:
      - 0.0
      - 0.0
      jitter: 0.1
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
    approach_speed: 0.3
    approach_distance: 2.0
    exit_speed: 0.4
    exit_timeout: 60.0
    max_wait: 5.0
  task:
    name: formation
    error_weight: 1.0
    error_root_weight: 1.0
    effort_weight: 0.01
    effort_root_weight: 0.25
    collision_weight: 1.0
    isolation_weight: 0.1
    min_neighbors: 2
  policy:
    name: thesis
    options: {}
    learner: null
scenario_overrides: []
num_worlds: 8
observation:
  encoding: objects_range
  objects: 6
evaluation:
  every: 500000
  validation_seeds:
  - 10000
  - 10010
  test_seeds:
  - 20000
  - 20020
  churn: train/scenarios/churn_eval.yaml
  scenarios:
  - thesis/basic_4
  - thesis/addition
  - thesis/extraction
