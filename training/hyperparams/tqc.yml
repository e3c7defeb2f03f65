# TQC hyperparameters (sb3-contrib, installed with rl_zoo3), keyed by env id: an RL
# Baselines3 Zoo file (python -m rl_zoo3.train --algo tqc --conf-file training/hyperparams/tqc.yml
# --gym-packages drill_env; see ppo.yml).  Numbers are written so that PyYAML reads numbers.
# `default` is used for ids not listed; an entry is used whole, `<<:` copies one entry.
# NOT TUNED: SAC's settings (sac.yml) with TQC's truncation (25 quantiles per critic, 2
# critics, top 2 dropped per net, RL Zoo's defaults); checked only by short runs.
default: &default
  n_timesteps: !!float 1.0e5
  policy: MlpPolicy
  n_envs: 1
  # observations normalised; rewards are already ~1 per step
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[64, 64], n_quantiles=25, n_critics=2)"
  callback: training.callbacks.EnvInfoLogger

DrillEnv/StickSlip-v0:
  <<: *default
  env_kwargs:
    randomize: true

# The set-point task: the residual over Z-Torque of ppo.yml's entry, gamma 0.995.
DrillEnv/SetPoint-v0: &set-point-residual
  <<: *default
  n_timesteps: !!float 2.0e5
  gamma: 0.995
  learning_starts: 10000
  env_kwargs:
    control_mode: torque
  vec_env_wrapper:
    - agents.residual.residual_vec_env:
        base: z-torque
        scale: [0.1, 1.0]

DrillEnv/SetPointSurface-v0:
  <<: *set-point-residual

# The set-point task, version 1 (the mean WOB at the bit is the set point): the v0 entry.
DrillEnv/SetPoint-v1:
  <<: *set-point-residual

DrillEnv/SetPointSurface-v1:
  <<: *set-point-residual
