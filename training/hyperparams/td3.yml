# TD3 hyperparameters, keyed by env id: an RL Baselines3 Zoo file
# (python -m rl_zoo3.train --conf-file training/hyperparams/td3.yml; see ppo.yml).
# Numbers are written so that PyYAML reads numbers (1.0e-3, not 1e-3).
# `default` is used for ids not listed; an entry is used whole (no inheritance), the
# YAML merge key `<<:` copies one entry into another.
default: &default
  n_timesteps: !!float 1.0e5
  policy: MlpPolicy
  n_envs: 1
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 1.0e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"
  callback: training.callbacks.EnvInfoLogger

# Measured on a 2-core CPU (torch on 1 thread, no evaluation): about 260 steps/s once
# learning starts, so the 1.0e5-step default takes about 6.5 min.
DrillEnv/StickSlip-v0:
  <<: *default
