# Resolved train config of the run in runs/join_near_dagger (task inline, overrides applied).
# Train it again: formation-env train --config runs/join_near_dagger/config.yaml --out DIR
name: join_near_dagger
description: DAgger from the privileged slot teacher, 6 x 10240 steps, [128, 128]
  tanh; no PPO.
algorithm: ppo
hyperparameters:
  n_steps: 2048
  batch_size: 256
network:
  net_arch:
  - 128
  - 128
  activation: tanh
  log_std_init: -3.0
  extractor: flatten
  object_layers:
  - 64
  - 64
normalize:
  observations: true
  rewards: false
  clip_obs: 10.0
total_timesteps: 61440
seed: 0
torch_threads: 1
action:
  scale: null
  residual: none
checkpoint:
  every: 20480
  keep: 2
imitation:
  teacher: slot
  gain: 5.0
  speed: null
  rounds: 6
  samples_per_round: 10240
  beta: 0.5
  epochs: 30
  batch_size: 256
  learning_rate: 0.001
  max_samples: 2000000
init_from: null
critic_warmup: 0
task:
  name: join_near
  description: The learner appears 0.1-0.4 m off a free slot of a settled formation
    and joins it.
  kind: join
  learner: nexus_1
  incumbents:
  - 3
  - 7
  start:
    mode: near
    offset:
    - 0.1
    - 0.4
    distance:
    - 2.0
    - 5.0
  noise_level:
  - 0.0
  - 1.0
  rotation_deg:
  - 15.0
  - 15.0
  max_time: 20.0
  end_on_collision: false
  success:
    tolerance: 0.05
    hold: 3.0
    min_neighbors: 2
    settle: 0.0
  reward:
    progress: 10.0
    error: 5.0
    displacement: 20.0
    edge_peak: 10.0
    collision: 1.0
    effort: 0.01
    time: 0.01
    hold: 0.1
    success: 20.0
  observation:
    history: 1
    last_action: true
    encoding: objects_range
    objects: 6
  others:
    name: thesis
    options: {}
    learner: null
  scenario: {}
task_overrides: []
n_envs: 1
num_worlds: 1
vec_env: auto
evaluation:
  every: 10240
  validation_seeds:
  - 10000
  - 10010
  test_seeds:
  - 20000
  - 20050
