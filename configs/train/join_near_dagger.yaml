# DAgger on the join_near task (configs/train/tasks/join_near.yaml) from the privileged slot
# teacher (formation_env/scenario/tasks/teacher.py): the teacher knows where the slot is and
# drives straight to it; the student sees only its scan (the 6 nearest objects with their
# ranges) and is cloned from the teacher's actions on the states it visits itself.
# No PPO step: total_timesteps is the imitation budget (6 rounds x 10240 learner steps).
# Measured on 2 loaded cores: ~10 min (the env alone is most of it).
name: join_near_dagger
description: DAgger from the privileged slot teacher, 6 x 10240 steps, [128, 128] tanh; no PPO.
task: join_near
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
  samples_per_round: 10240
  beta: 0.5
  epochs: 30
  batch_size: 256
  learning_rate: 1.0e-3
total_timesteps: 61440
seed: 0
torch_threads: 1
evaluation:
  every: 10240
  validation_seeds: [10000, 10010]
  test_seeds: [20000, 20050]
checkpoint: {every: 20480, keep: 2}
