algo: ppo
env_id: DrillEnv/SetPoint-v0
hyperparams:
  n_timesteps: 1200000
  policy: MlpPolicy
  n_envs: 16
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  learning_rate: 0.0003
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)
  env_kwargs: {control_mode: torque}
  residual: z-torque
  residual_scale: (0.1, 1.0)
hyperparams_source:
  file: /work/main/training/hyperparams/ppo.yml
  entry: DrillEnv/SetPoint-v0
  overrides: {}
seed: 0
device: cpu
vec_env: native
eval_freq: 200000
eval_episodes: 4
save_freq: 50000
command: python -m training.train --algo ppo --env DrillEnv/SetPoint-v0 --vec-env
  native --seed 0 --eval-freq 200000 --eval-episodes 4 --no-progress-bar --verbose
  0 -f /tmp/train/logs
versions: {python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0,
  numpy: 2.4.6, drill_env: 0.1.0}
started: 2026-12-16T00:51:16+0000
result: {status: finished, timesteps: 1200128, wall_time_s: 923.4, steps_per_s: 1299.7,
  finished: '2026-12-16T01:06:44+0000'}
