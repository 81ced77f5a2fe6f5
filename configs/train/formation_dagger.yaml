# DAgger for the shared policy from the thesis's gradient law without its dead-zone memory
# (imitation.teacher: gradient, baselines/learned/imitation.py): the thesis controller's
# anti-shake rule reads the robot's last two commands, which the shared policy does not
# observe, so its commands are not a function of the policy's observation and cloning them
# generalises poorly (docs/starting-right.md). The law on the robot's own 6 nearest objects
# is; the memoryless dead zone of 0.02 m/s (action.dead_zone) is applied to whatever acts.
# No PPO step: total_timesteps is the imitation budget (rounds x samples_per_round rows).
name: formation_dagger
description: Shared policy cloned with DAgger from the memoryless gradient law (4 x 400k rows), [256, 256] tanh, objects with ranges, scale 0.2 m/s, dead zone 0.02 m/s.
task: formation
scenario: train/scenarios/churn_train.yaml
num_worlds: 32
observation: {encoding: objects_range, objects: 6}
action: {scale: 0.2, dead_zone: 0.02}
imitation:
  teacher: gradient
  rounds: 4
  samples_per_round: 400000
  beta: 0.5
  epochs: 12
  batch_size: 512
  learning_rate: 1.0e-3
network: {net_arch: [256, 256], activation: tanh, log_std_init: -3.0}
normalize: {observations: true, rewards: false, clip_obs: 10.0}
total_timesteps: 1600000
seed: 0
torch_threads: 1
evaluation:
  every: 400000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds: [10000, 10003]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 400000, keep: 2}
