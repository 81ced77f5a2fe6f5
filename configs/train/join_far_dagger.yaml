# DAgger on the join_far task (configs/train/tasks/join_far.yaml) from the privileged slot
# teacher (formation_env/scenario/tasks/teacher.py): the teacher knows where the slot nearest
# the start is and drives straight to it from 2-5 m; the student sees only its scan (the 6
# nearest objects with their ranges) and is cloned from the teacher's actions on the states
# it visits itself. No PPO step: total_timesteps is the imitation budget (6 rounds x 20480).
name: join_far_dagger
description: DAgger from the privileged slot teacher, 6 x 20480 steps, [128, 128] tanh; no PPO.
task: join_far
task_overrides:
  - observation.encoding=objects_range   # the 6 nearest objects of the scan, with their ranges
algorithm: ppo
hyperparameters: {n_steps: 2048, batch_size: 256}
network: {net_arch: [128, 128], activation: tanh, log_std_init: -3.0}
n_envs: 1
normalize: {observations: true, rewards: false, clip_obs: 10.0}
imitation:
  teacher: slot
  gain: 5.0                # 1/s: saturates at max_speed beyond 0.12 m from the slot
  rounds: 6
  samples_per_round: 20480
  beta: 0.5
  epochs: 30
  batch_size: 256
  learning_rate: 1.0e-3
total_timesteps: 122880
seed: 0
torch_threads: 1
evaluation:
  every: 20480
  validation_seeds: [10000, 10010]
  test_seeds: [20000, 20050]
checkpoint: {every: 40960, keep: 2}
