"""Stable-Baselines3 training, evaluation and benchmark scripts (filled by the training issue)."""
