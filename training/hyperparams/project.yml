# Settings of python -m training.train that are not RL Zoo hyperparameters, keyed by env id
# (`default` for ids not listed), for every algorithm.  RL Zoo itself takes them from its
# command line (--eval-freq, --eval-episodes).
#   eval_freq: evaluate every eval_freq env steps (all training envs together)
#   eval_episodes: deterministic episodes per evaluation
default:
  eval_freq: 25000
  eval_episodes: 5

# The set-point ids: episodes of 3000 steps; 4 episodes every 200000 steps.
DrillEnv/SetPoint-v0: &set-point
  eval_freq: 200000
  eval_episodes: 4

DrillEnv/SetPointSurface-v0: *set-point
DrillEnv/SetPoint-v1: *set-point
DrillEnv/SetPointSurface-v1: *set-point
