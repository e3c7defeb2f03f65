algo: ppo
env_id: DrillEnv/StickSlip-v2
hyperparams: {n_timesteps: 400000, policy: MlpPolicy, n_envs: 8, normalize: true,
  n_steps: 512, batch_size: 256, n_epochs: 10, gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0,
  clip_range: 0.2, learning_rate: 0.0003, max_grad_norm: 0.5, policy_kwargs: 'dict(net_arch=dict(pi=[64,
    64], vf=[64, 64]), log_std_init=-0.5)', callback: training.callbacks.EnvInfoLogger}
hyperparams_source:
  file: /work/main/training/hyperparams/ppo.yml
  entry: default
  overrides: {}
seed: 0
device: cpu
vec_env: native
eval_freq: 25000
eval_episodes: 5
save_freq: 50000
command: python -m training.train --algo ppo --env DrillEnv/StickSlip-v2 -n 400000
  --vec-env native --num-threads 1 -f /tmp/tv2/logs --no-progress-bar --verbose 1
versions: {python: 3.11.7, stable_baselines3: 2.9.2, sb3_contrib: 2.9.2, rl_zoo3: 2.9.2,
  optuna: 5.1.0, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6, drill_env: 0.1.0}
started: 2026-12-16T10:09:07+0000
result: {status: finished, timesteps: 401408, wall_time_s: 1299.08, steps_per_s: 309.0,
  ep_return_mean: 956.467, finished: '2026-12-16T10:30:53+0000'}
