"""Baseline controllers (fixed speed, PI, impedance matching) and trained-policy wrappers.

Filled by the controllers issue; every controller will implement SB3's predictor protocol
``predict(observation, state=None, episode_start=None, deterministic=True)``.
"""
