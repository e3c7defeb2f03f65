"""Rendering of every registered id: ``render_mode="rgb_array"`` frames and
``gymnasium.wrappers.RecordVideo`` (which needs MoviePy, an optional dependency of
Gymnasium: ``pip install "gymnasium[other]"``; without it the video test is skipped and the
frame test still runs)."""

from __future__ import annotations

import importlib.util
import os

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)

# the newest version of every registered family (v0 and v1 differ only in the WOB law)
_OURS = sorted((i for i in gym.registry if i.startswith("DrillEnv/")), key=lambda i: int(i.rsplit("-v", 1)[1]))
IDS = sorted({i.rsplit("-v", 1)[0]: i for i in _OURS}.values())
STEPS = 4


def test_every_id_is_covered():
    assert len(IDS) >= 5


# a short warm-up keeps the test fast (the default 120 s of drilling is physics, not rendering)
FAST = {"warmup_s": 2.0, "warmup_jitter_s": 0.0}


def _check_frames(frames):
    for frame in frames:
        assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
        assert frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[0] > 16 and frame.shape[1] > 16
        assert frame.shape == frames[0].shape  # a video needs one frame size
        assert frame.shape[0] % 2 == 0 and frame.shape[1] % 2 == 0  # yuv420p (H.264) needs even sizes
    assert frames[-1].std() > 0  # not a blank image
    assert not np.array_equal(frames[0], frames[-1])  # the traces grew


@pytest.mark.parametrize("env_id", IDS)
def test_record_video_on_every_id(env_id, tmp_path):
    """RecordVideo on ``render_mode="rgb_array"``: the frames it captures are valid HxWx3
    uint8 images of one size, and closing writes the mp4 (skipped without MoviePy, with the
    frames still checked through env.render())."""
    if importlib.util.find_spec("moviepy") is None:
        env = gym.make(env_id, render_mode="rgb_array", **FAST)
        try:
            env.reset(seed=0)
            frames = [env.render()]
            for _ in range(STEPS):
                env.step(env.action_space.sample())
                frames.append(env.render())
        finally:
            env.close()
        _check_frames(frames)
        pytest.skip('frames checked; RecordVideo writes with MoviePy, not installed (pip install "gymnasium[other]")')
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make(env_id, render_mode="rgb_array", **FAST), str(tmp_path / "videos"),
                      episode_trigger=lambda e: e == 0, name_prefix="clip", disable_logger=True)
    try:
        env.reset(seed=0)
        for _ in range(STEPS):
            env.step(env.action_space.sample())
        frames = list(env.recorded_frames)
        assert len(frames) == STEPS + 1  # the reset frame and one per step
        _check_frames(frames)
    finally:
        env.close()  # stops the recording and writes the file
    files = sorted(os.listdir(tmp_path / "videos"))
    assert files == ["clip-episode-0.mp4"]
    assert (tmp_path / "videos" / files[0]).stat().st_size > 1000
