# DAgger on the leave_interior task (configs/train/tasks/leave_interior.yaml) from the
# privileged gap teacher (formation_env/scenario/tasks/teacher.py): at the episode's first
# step the teacher picks the gap between two of the six neighbours whose outward ray is
# clearest of the robots beyond, then drives through its middle at 0.55 m/s. The student sees
# only its scan: the 12 nearest objects with their ranges (the six neighbours and what lies
# beyond them, which decides the gap), and is cloned from the teacher's actions on the states
# it visits itself. No PPO step: total_timesteps is the imitation budget (6 rounds x 10240).
name: leave_interior_dagger
description: DAgger from the privileged gap teacher, 6 x 10240 steps, 12 objects, [128, 128] tanh; no PPO.
task: leave_interior
task_overrides:
  - observation.encoding=objects_range   # nearest objects of the scan, with their ranges
  - observation.objects=12
algorithm: ppo
hyperparameters: {n_steps: 2048, batch_size: 256}
network: {net_arch: [128, 128], activation: tanh, log_std_init: -3.0}
n_envs: 1
normalize: {observations: true, rewards: false, clip_obs: 10.0}
imitation:
  teacher: gap
  gain: 8.0                # 1/s: back onto the gap's bisector
  speed: 0.55              # m/s along the gap's normal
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
