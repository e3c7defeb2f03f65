algo: ppo
env_id: DrillEnv/StickSlip-v0
hyperparams:
  n_timesteps: 600000
  policy: MlpPolicy
  n_envs: 8
  normalize: true
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  learning_rate: 0.0003
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)
  env_kwargs: {randomize: true}
hyperparams_source:
  file: /work/main/training/hyperparams/ppo.yml
  entry: DrillEnv/StickSlip-v0
  overrides: {}
seed: 0
device: cpu
vec_env: dummy
eval_freq: 25000
eval_episodes: 5
save_freq: 50000
command: python -m training.train --algo ppo --env DrillEnv/StickSlip-v0 --env-kwargs
  randomize=True --log-folder logs --no-progress-bar
versions: {python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0,
  numpy: 2.4.6, drill_env: 0.1.0}
started: 2026-12-13T04:01:18+0000
result: {status: finished, timesteps: 602112, wall_time_s: 270.86, steps_per_s: 2223.0,
  finished: '2026-12-13T04:05:51+0000'}
