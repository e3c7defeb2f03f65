# SAC hyperparameters, keyed by env id: an RL Baselines3 Zoo file
# (python -m rl_zoo3.train --conf-file training/hyperparams/sac.yml; see ppo.yml).
# Numbers are written so that PyYAML reads numbers (3.0e-4, not 3e-4).
# `default` is used for ids not listed; an entry is used whole (no inheritance), the
# YAML merge key `<<:` copies one entry into another.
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
  policy_kwargs: "dict(net_arch=[64, 64])"
  callback: training.callbacks.EnvInfoLogger

# Measured on a 2-core CPU (torch on 1 thread, evaluation every 25000 steps x 5 episodes):
# 164 steps/s, the 1.0e5-step default in 609 s (about 10 min); evaluation return 818-855
# (PPO's default reaches 925).  net_arch [256, 256] ran at about 75 steps/s.
DrillEnv/StickSlip-v0:
  <<: *default

# The set-point task (episodes of 3000 steps): the residual over Z-Torque of ppo.yml's entry
# (torque mode, +-0.1 of the motor torque, full WOB trim), gamma 0.995 as for PPO.
# NOT TUNED: a starting point checked only by short runs (it trains and saves); PPO's entry
# is the tuned one for this id.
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
