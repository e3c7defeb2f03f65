"""Shared test set-up: keep Gymnasium's own TimeLimit whatever a test imports.

Importing ``rl_zoo3`` (the training tests do) replaces ``gymnasium.wrappers.TimeLimit``
process-wide with RL Zoo's ``PatchedTimeLimit``, which adds ``TimeLimit.truncated`` to the
info and changes ``truncated`` when an episode terminates at its last step.  The tests that
compare our envs with Gymnasium's wrappers must see Gymnasium's, in any test order, so every
test starts and ends with the originals.
"""

import gymnasium
import gymnasium.envs.registration
import gymnasium.wrappers
import gymnasium.wrappers.common
import pytest

_ORIGINALS = [(module, "TimeLimit", getattr(module, "TimeLimit"))
              for module in (gymnasium.wrappers, gymnasium.wrappers.common, gymnasium.envs.registration)
              if hasattr(module, "TimeLimit")]


def _restore():
    for module, name, value in _ORIGINALS:
        setattr(module, name, value)


@pytest.fixture(autouse=True)
def _gymnasium_time_limit():
    _restore()
    yield
    _restore()
