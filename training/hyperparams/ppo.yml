# PPO hyperparameters, keyed by env id: an RL Baselines3 Zoo file, read as it is by
#   python -m rl_zoo3.train --algo ppo --env ID --gym-packages drill_env --conf-file training/hyperparams/ppo.yml
# and by python -m training.train (which reads the strings without eval).
# Numbers are written so that PyYAML reads numbers (3.0e-4, not 3e-4).
# `default` is used for ids not listed; an entry is used whole (no inheritance), the
# YAML merge key `<<:` copies one entry into another.  Evaluation budgets of
# training.train are in project.yml (RL Zoo takes them from --eval-freq/--eval-episodes).
# callback: the env's metrics (stick-slip severity, ROP, reward terms) under env/ in the logs.
default: &default
  n_timesteps: !!float 6.0e5
  policy: MlpPolicy
  n_envs: 8
  normalize: true          # VecNormalize, observations and rewards
  n_steps: 512             # rollout of 8 x 512 = 4096 steps (6.8 episodes of 600 steps)
  batch_size: 256
  n_epochs: 10
  gamma: 0.99              # horizon ~100 steps = 10 s, several stick-slip periods
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  learning_rate: 3.0e-4
  max_grad_norm: 0.5
  # std 0.6 at the start (exp(-0.5)): actions in [-1, 1], less clipping than SB3's 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
  callback: training.callbacks.EnvInfoLogger

# Default budget, measured on a 2-core CPU (torch on 1 thread, DummyVecEnv, progress bar,
# evaluation every 25000 steps x 5 episodes): `python -m training.train --algo ppo --env
# DrillEnv/StickSlip-v0` trained 602112 steps in 288 s (2090 steps/s; 1805 steps/s over a
# 1.0e6-step run with other work on the machine), about 5 min in all.  The evaluation return
# had levelled off by then (925 at 6.0e5 steps, 925 at 1.0e6; fixed speed at 110 rpm and
# 100 kN scores -21).  1.0e6 steps (about 9.5 min) is the most that fits 12 min on 2 cores.
# Trained with scenario randomisation (friction, WOB, string length, damping, initial rpm):
# without it the policy fitted the one nominal scenario and failed on the others of the
# benchmark (SSI 1.1-1.4 on 6 of 7); with it, 602112 steps in 271 s, SSI 0.05-0.10 on all 7.
DrillEnv/StickSlip-v0:
  <<: *default
  env_kwargs:
    randomize: true

# The ROP task on the drag-bit law (RGD, episodes of 60 s at 0.1 s: 600 steps; formations
# drawn at every reset).  The default entry with -n 400000 (trained so), on the 2-core machine shared with other
# work: 401408 steps in 1299 s (309 steps/s, native vector env of 8); evaluation return 602 at
# 25k steps, 900 at 100k, best 1336 at 325k, 995 at 400k (not levelled off).  The shipped
# models/ppo_StickSlip-v2/ is this run's best model (seed 0).
DrillEnv/StickSlip-v2:
  <<: *default

# The set-point task (episodes of 60 s at 0.02 s: 3000 steps).  The default policy is a
# residual over Z-Torque (agents/residual.py): the action is Z-Torque's (torque mode, tuned
# on the nominal string, set points read from the observation) plus a learned correction of
# +-0.1 of the motor-torque range (+-3.5 kN m) and the full WOB trim (+-15 %); the policy
# also sees Z-Torque's action (vec_env_wrapper: agents.residual.residual_vec_env, below
# VecNormalize).  gamma 0.995: a horizon of 200 steps = 4 s, about one
# stick-slip period.
DrillEnv/SetPoint-v0: &set-point-residual
  n_timesteps: !!float 1.2e6
  policy: MlpPolicy
  n_envs: 16
  normalize: true
  n_steps: 256             # rollout of 16 x 256 = 4096 steps
  batch_size: 512
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  learning_rate: 3.0e-4
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  env_kwargs:
    control_mode: torque
  vec_env_wrapper:
    - agents.residual.residual_vec_env:
        base: z-torque
        scale: [0.1, 1.0]
  callback: training.callbacks.EnvInfoLogger

DrillEnv/SetPointSurface-v0:
  <<: *set-point-residual

# The set-point task, version 1 (the mean WOB at the bit is the set point): the v0 entry.
DrillEnv/SetPoint-v1:
  <<: *set-point-residual

DrillEnv/SetPointSurface-v1:
  <<: *set-point-residual
