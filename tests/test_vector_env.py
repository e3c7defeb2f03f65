"""Tests of the native vector env, drill_env.envs.StickSlipVectorEnv.

The contract (class docstring of StickSlipVectorEnv): sub-env i of ``num_envs`` behaves
exactly as a single env ``gym.make(id, max_episode_steps=T, **kwargs)`` reset with seed
``seed + i``, stepped with the same actions and, in the default NEXT_STEP autoreset mode,
reset with ``reset()`` on the step after its episode ended.  Most tests therefore compare
the vector env with a reference made of single envs (:class:`SingleEnvs`), over a few
short episodes (small ``max_episode_steps``), and otherwise check the Gymnasium vector-env
conventions (spaces, dtypes, info masks, autoreset modes, wrappers).

Resets use ``initial_state="steady"`` or a short ``warmup_s`` to stay fast.
"""

from __future__ import annotations

import copy
import math
import pickle
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers.vector import DictInfoToList, NormalizeObservation, RecordEpisodeStatistics

import drill_env  # noqa: F401  (registers the ids)
from drill_env.envs import StickSlipEnv, StickSlipVectorEnv

ENV_IDS = ("DrillEnv/StickSlip-v0", "DrillEnv/StickSlipTorque-v0", "DrillEnv/StickSlipSurface-v0")
# the v0 ids' WOB law, so that vector envs built here match single envs made from the v0 ids
# (and the twist-off thresholds below were set on it)
V0_LAW = {"wob_law": "eq18-as-printed"}
STEADY = {"initial_state": "steady", **V0_LAW}
WARM = {"warmup_s": 2.0, **V0_LAW}  # a short warm-up: the string is already oscillating
CONTROL_DT_S = 0.1
RTOL = ATOL = 1e-12


# ============================================================================ helpers
MODE_NAMES = {"next-step": AutoresetMode.NEXT_STEP, "same-step": AutoresetMode.SAME_STEP,
              "disabled": AutoresetMode.DISABLED}


def as_mode(mode) -> AutoresetMode:
    """An autoreset mode as the vector env takes it: the enum, its value or its dashed name."""
    return mode if isinstance(mode, AutoresetMode) else MODE_NAMES.get(mode) or AutoresetMode(mode)


def random_actions(n_steps: int, n_envs: int, seed: int = 0, scale: float = 1.0) -> np.ndarray:
    """(n_steps, n_envs, 2) float32 actions; the actions of sub-env i depend on (seed, i) only,
    so the same sub-env gets the same actions whatever ``n_envs``."""
    cols = [np.random.default_rng([seed, i]).uniform(-scale, scale, size=(n_steps, 2)) for i in range(n_envs)]
    return np.stack(cols, axis=1).astype(np.float32)


def flat_single_info(info: dict) -> dict:
    """A single env's info as {key: value}, the scenario entries as 'scenario.<key>'."""
    out = {}
    for key, value in info.items():
        if key == "scenario":
            out.update({f"scenario.{k}": v for k, v in value.items()})
        elif key != "TimeLimit.truncated":  # added by rl_zoo3's TimeLimit patch once training is imported
            out[key] = value
    return out


def flat_vector_info(info: dict, i: int) -> dict:
    """The entries of sub-env i in a vector info (those its Gymnasium masks mark present),
    flattened as :func:`flat_single_info`."""
    out = {}
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = info["_" + key]  # every key has its mask
        if key == "scenario":  # nested: its own masks where it has them (SyncVectorEnv), else the outer
            for k, v in value.items():
                if not k.startswith("_") and mask[i] and value.get("_" + k, mask)[i]:
                    out[f"scenario.{k}"] = v[i]
        elif mask[i]:
            out[key] = value[i]
    return out


def assert_values_close(a, b, where: str, scale: float = 0.0) -> None:
    """Equal to round-off: |a - b| <= 1e-12 max(|b|, scale), ``scale`` the magnitude of that
    quantity over the run (a torque near zero carries the round-off of a 10 kN m signal)."""
    if isinstance(a, (bool, np.bool_)) or isinstance(b, (bool, np.bool_)):
        assert isinstance(a, (bool, np.bool_)) and isinstance(b, (bool, np.bool_)), where
        assert bool(a) == bool(b), f"{where}: {a} != {b}"
        return
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b) or math.isinf(a) or math.isinf(b):
        assert (math.isnan(a) and math.isnan(b)) or a == b, f"{where}: {a} != {b}"
        return
    assert abs(a - b) <= ATOL + RTOL * max(abs(b), scale), f"{where}: {a!r} != {b!r}"


def info_scales(infos) -> dict:
    """{key: the largest finite magnitude of that info value} over nested lists of flat infos."""
    scales: dict = {}
    stack = [infos]
    while stack:
        x = stack.pop()
        if isinstance(x, dict):
            for k, v in x.items():
                if not isinstance(v, (bool, np.bool_)) and math.isfinite(float(v)):
                    scales[k] = max(scales.get(k, 0.0), abs(float(v)))
        elif isinstance(x, (list, tuple)):
            stack.extend(x)
    return scales


def assert_infos_close(a: dict, b: dict, where: str, scales: dict | None = None) -> None:
    assert a.keys() == b.keys(), f"{where}: keys differ: {sorted(set(a) ^ set(b))}"
    for key in a:
        assert_values_close(a[key], b[key], f"{where}[{key!r}]", (scales or {}).get(key, 0.0))


def assert_obs_close(a, b, err_msg="observations") -> None:
    """float32 observations computed from float64 signals equal to round-off: a 1e-15
    difference may flip the last float32 bit."""
    np.testing.assert_allclose(a, b, rtol=3e-7, atol=1e-7, err_msg=err_msg)


@dataclass
class Trajectory:
    """The outputs of a reset and ``len(actions)`` steps of N sub-envs.  ``infos[k][i]`` the
    flat info of sub-env i after step k (k = 0: the reset); ``finals[k - 1][i]`` (SAME_STEP
    mode) ``(final_obs, flat final_info)`` of a sub-env whose episode ended at step k, else None."""

    obs: list = field(default_factory=list)
    rewards: list = field(default_factory=list)
    terminated: list = field(default_factory=list)
    truncated: list = field(default_factory=list)
    infos: list = field(default_factory=list)
    finals: list = field(default_factory=list)

    def arrays(self):
        return (np.array(self.obs), np.array(self.rewards), np.array(self.terminated), np.array(self.truncated))


class SingleEnvs:
    """The reference: N single envs made with ``gym.make`` (time limit ``max_episode_steps``),
    sub-env i reset with seed ``seed + i``; autoreset as the vector env's ``autoreset_mode``."""

    def __init__(self, env_id: str, n: int, max_episode_steps: int, autoreset_mode="next-step", **kwargs):
        self.envs = [gym.make(env_id, max_episode_steps=max_episode_steps, **kwargs) for _ in range(n)]
        self.mode = as_mode(autoreset_mode)
        self.done = [False] * n
        self.n = n
        self.obs = [None] * n

    def reset(self, seed=None, options=None, mask=None):
        """(obs (N, d), [flat info or {} where not reset])."""
        infos = [{} for _ in range(self.n)]
        for i, env in enumerate(self.envs):
            if mask is not None and not mask[i]:
                continue
            s = None if seed is None else (seed[i] if isinstance(seed, list) else seed + i)
            self.obs[i], info = env.reset(seed=s, options=options)
            infos[i] = flat_single_info(info)
            self.done[i] = False
        return np.array(self.obs), infos

    def step(self, actions):
        """(obs, rewards, terminated, truncated, infos, finals) as the vector env."""
        rewards, terms, truncs, infos, finals = [], [], [], [], []
        for i, env in enumerate(self.envs):
            final = None
            if self.done[i] and self.mode == AutoresetMode.NEXT_STEP:
                obs, info = env.reset()
                reward, term, trunc = 0.0, False, False
            else:
                assert not self.done[i]
                obs, reward, term, trunc, info = env.step(actions[i])
                if (term or trunc) and self.mode == AutoresetMode.SAME_STEP:
                    final = (obs, flat_single_info(info))
                    obs, info = env.reset()
            self.done[i] = (term or trunc) and self.mode != AutoresetMode.SAME_STEP
            self.obs[i] = obs
            rewards.append(reward)
            terms.append(term)
            truncs.append(trunc)
            infos.append(flat_single_info(info))
            finals.append(final)
        return np.array(self.obs), np.array(rewards), np.array(terms), np.array(truncs), infos, finals

    def close(self):
        for env in self.envs:
            env.close()


def step_copy(envs, actions):
    """``envs.step(actions)``, every returned array copied at once.  (The vector env writes into
    the ``truncated`` array it returned when it later resets that sub-env: see
    :func:`test_returned_arrays_not_modified_by_the_next_autoreset`; the other tests look at the
    values as returned.)"""
    return copy.deepcopy(envs.step(actions))


def vector_step(envs, actions):
    """A vector env's step as :meth:`SingleEnvs.step` returns it."""
    obs, rewards, terms, truncs, info = step_copy(envs, actions)
    n = len(rewards)
    infos = [flat_vector_info(info, i) for i in range(n)]
    finals = [None] * n
    if "final_obs" in info:
        for i in np.flatnonzero(info["_final_obs"]):
            assert info["_final_info"][i]
            finals[i] = (info["final_obs"][i], flat_vector_info(info["final_info"], i))
    return obs, rewards, terms, truncs, infos, finals


def vector_reset(envs, seed=None, options=None, mask=None):
    opts = dict(options or {})
    if mask is not None:
        opts["reset_mask"] = np.asarray(mask, dtype=bool)
    obs, info = envs.reset(seed=seed, options=opts or None)
    return obs, [flat_vector_info(info, i) for i in range(len(obs))]


def rollout(envs, actions, seed, options=None) -> Trajectory:
    """Reset (seed) then step through ``actions``; ``envs`` a vector env or SingleEnvs."""
    is_vector = not isinstance(envs, SingleEnvs)
    traj = Trajectory()
    obs, infos = (vector_reset(envs, seed, options) if is_vector else envs.reset(seed, options))
    traj.obs.append(obs)
    traj.infos.append(infos)
    for a in actions:
        obs, r, te, tr, infos, finals = vector_step(envs, a) if is_vector else envs.step(a)
        traj.obs.append(obs)
        traj.rewards.append(r)
        traj.terminated.append(te)
        traj.truncated.append(tr)
        traj.infos.append(infos)
        traj.finals.append(finals)
    return traj


def assert_trajectories_match(vec: Trajectory, ref: Trajectory) -> None:
    v_obs, v_r, v_te, v_tr = vec.arrays()
    r_obs, r_r, r_te, r_tr = ref.arrays()
    assert v_obs.dtype == np.float32 and v_obs.shape == r_obs.shape
    assert_obs_close(v_obs, r_obs)
    np.testing.assert_array_equal(v_te, r_te, err_msg="terminated")
    np.testing.assert_array_equal(v_tr, r_tr, err_msg="truncated")
    np.testing.assert_allclose(v_r, r_r, rtol=RTOL, atol=ATOL, err_msg="rewards")
    scales = info_scales(ref.infos)
    for k, (vi, ri) in enumerate(zip(vec.infos, ref.infos, strict=True)):
        for i in range(len(vi)):
            assert_infos_close(vi[i], ri[i], f"info of sub-env {i} after step {k}", scales)
    for k, (vf, rf) in enumerate(zip(vec.finals, ref.finals, strict=True)):
        for i in range(len(vf)):
            assert (vf[i] is None) == (rf[i] is None), f"final of sub-env {i} at step {k + 1}"
            if vf[i] is not None:
                assert_obs_close(vf[i][0], rf[i][0])
                assert_infos_close(vf[i][1], rf[i][1], f"final_info of sub-env {i} at step {k + 1}", scales)


def make_vec(env_id: str, n: int, **kwargs) -> VectorEnv:
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def compare_with_singles(env_id, n, n_steps, max_episode_steps, seed=0, options=None, action_scale=1.0,
                         autoreset_mode="next-step", **kwargs):
    """Roll out the vector env and the single-env reference with the same seeds and actions;
    assert they match; return both trajectories."""
    actions = random_actions(n_steps, n, seed=seed, scale=action_scale)
    envs = make_vec(env_id, n, max_episode_steps=max_episode_steps, autoreset_mode=autoreset_mode, **kwargs)
    ref = SingleEnvs(env_id, n, max_episode_steps, autoreset_mode=autoreset_mode, **kwargs)
    vec_traj = rollout(envs, actions, seed, options)
    ref_traj = rollout(ref, actions, seed, options)
    envs.close()
    ref.close()
    assert_trajectories_match(vec_traj, ref_traj)
    return vec_traj, ref_traj


def n_resets(traj: Trajectory) -> int:
    """Number of episode ends in a trajectory."""
    _, _, te, tr = traj.arrays()
    return int(np.sum(te | tr))


# ============================================================================ 1. equivalence with single envs
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_matches_single_envs_across_autoresets(env_id):
    vec, _ = compare_with_singles(env_id, n=4, n_steps=24, max_episode_steps=7, seed=11, **WARM)
    _, _, te, tr = vec.arrays()
    assert tr.sum() >= 4 * 2  # every sub-env went through several episodes
    # the autoreset steps: the step after each truncation returns reward 0 and a new episode
    k, i = np.nonzero(tr[:-1])
    assert np.all(np.array(vec.rewards)[k + 1, i] == 0.0)
    assert all(vec.infos[kk + 2][ii]["time_s"] == 0.0 for kk, ii in zip(k, i))


def test_matches_single_envs_randomized():
    vec, _ = compare_with_singles("DrillEnv/StickSlip-v0", n=5, n_steps=20, max_episode_steps=6, seed=3,
                                  randomize=True, **WARM)
    # the scenarios were drawn: different between sub-envs and between episodes of a sub-env
    first = [vec.infos[0][i]["scenario.pipe_length_m"] for i in range(5)]
    rpm = {round(vec.infos[k][i]["scenario.rpm"], 9) for k in range(len(vec.infos)) for i in range(5)}
    assert len(set(first)) > 1
    assert len(rpm) > 5


def test_matches_single_envs_surface_noise_telemetry():
    # 300 steps in episodes of 280: the pre-drawn noise block (256 draws) is refilled mid-episode
    vec, _ = compare_with_singles("DrillEnv/StickSlip-v0", n=3, n_steps=300, max_episode_steps=280, seed=5,
                                  observe="surface", sensor_noise=0.02, telemetry_period_s=0.5,
                                  telemetry_delay_s=1.0, **STEADY)
    obs = np.array(vec.obs)
    assert obs.shape == (301, 3, 11)
    assert len(np.unique(obs[1:50, 0, 9])) > 2  # telemetry samples arrive
    assert not np.array_equal(obs[:, 0, 0], obs[:, 1, 0])  # noise differs between sub-envs


def test_noise_block_refill_while_another_sub_env_autoresets():
    # sensor noise is pre-drawn in blocks of 256 per sub-env; sub-env 0 needs a new block at
    # step 256, the step at which sub-env 1 autoresets (a forced twist-off at step 255)
    n, T = 2, 400
    kw = dict(observe="surface", sensor_noise=0.01, twist_off_torque_n_m=7500.0, **STEADY)
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=T, **kw)
    ref = SingleEnvs("DrillEnv/StickSlip-v0", n, T, **kw)
    steady = np.tile(envs.action_for(110.0, 100e3), (n, 1))  # no twist-off at the nominal set points
    assert_obs_close(vector_reset(envs, seed=0)[0], ref.reset(seed=0)[0])
    for k in range(1, 261):
        if k == 255:  # a heavy WOB: over the twist-off torque at the first step
            mask, options = [False, True], {"wob_n": 150e3}
            v_obs, _ = vector_reset(envs, options=options, mask=mask)
            assert_obs_close(v_obs, ref.reset(options=options, mask=mask)[0])
        v, r = vector_step(envs, steady), ref.step(steady)
        assert_obs_close(v[0], r[0], err_msg=f"obs at step {k}")
        np.testing.assert_allclose(v[1], r[1], rtol=RTOL, atol=ATOL)
        np.testing.assert_array_equal(v[2], r[2])
        assert list(v[2]) == ([False, True] if k == 255 else [False, False]), k
    for i in range(n):
        assert_infos_close(v[4][i], r[4][i], f"sub-env {i}", info_scales(r[4]))


def test_matches_single_envs_torque_mode_with_clipped_actions():
    compare_with_singles("DrillEnv/StickSlip-v0", n=3, n_steps=16, max_episode_steps=5, seed=2, action_scale=1.5,
                         control_mode="torque", warmup_s=5.0)


def test_matches_single_envs_with_reset_options():
    # reset options apply to every sub-env of the reset, not to the autoresets that follow
    options = {"rpm": 90.0, "wob_n": 110e3, "friction_coefficient": 0.045}
    vec, _ = compare_with_singles("DrillEnv/StickSlip-v0", n=3, n_steps=8, max_episode_steps=4, seed=1,
                                  options=options, **STEADY)
    assert [vec.infos[0][i]["scenario.rpm"] for i in range(3)] == [90.0] * 3
    assert [vec.infos[5][i]["scenario.rpm"] for i in range(3)] == [110.0] * 3  # after the autoreset


@pytest.mark.parametrize("twist_off", [2000.0, 7000.0])
def test_matches_single_envs_with_terminations(twist_off):
    vec, _ = compare_with_singles("DrillEnv/StickSlip-v0", n=5, n_steps=24, max_episode_steps=8, seed=1,
                                  twist_off_torque_n_m=twist_off, **WARM)
    _, rewards, te, tr = vec.arrays()
    assert te.sum() >= 3
    k, i = np.nonzero(te[:-1])
    assert all(vec.infos[kk + 1][ii]["twist_off"] for kk, ii in zip(k, i))
    # the step after a termination is the autoreset
    assert np.all(rewards[k + 1, i] == 0.0) and not np.any(te[k + 1, i])
    if twist_off == 2000.0:  # every step of an episode exceeds it: terminated, reset, terminated, ...
        np.testing.assert_array_equal(te, np.tile([True, False], 12)[:, None].repeat(5, axis=1))
    else:  # episodes end at different steps in different sub-envs
        assert len({tuple(col) for col in te.T}) > 1


# ============================================================================ 2. batch sizes
@pytest.mark.parametrize("n, randomize", [(9, False), (70, False), (130, False), (130, True)])
def test_sub_env_results_do_not_depend_on_num_envs(n, randomize):
    # the kernel runs a lone string in a tile of one, the rest in tiles of 8 (9: 8 + 1) and of
    # 64 (70: 64 + 6); from 128 rows the kernel and the post-processing run in parallel.
    # randomize: the rows are split between the string models (one kernel call per model).
    kw = dict(max_episode_steps=4, twist_off_torque_n_m=7000.0, randomize=randomize, **WARM)
    n_steps, seed = 10, 4
    actions = random_actions(n_steps, n, seed=seed)
    big = rollout(StickSlipVectorEnv(num_envs=n, **kw), actions, seed)
    for i in (0, n - 1):
        small = rollout(StickSlipVectorEnv(num_envs=1, **kw), actions[:, i:i + 1], seed + i)
        scales = info_scales(small.infos)
        for k in range(n_steps + 1):
            assert_obs_close(big.obs[k][i], small.obs[k][0], err_msg=f"obs {i} step {k}")
            assert_infos_close(big.infos[k][i], small.infos[k][0], f"info of sub-env {i} step {k}", scales)
        np.testing.assert_allclose(np.array(big.rewards)[:, i], np.array(small.rewards)[:, 0], rtol=RTOL, atol=ATOL)
        for name in ("terminated", "truncated"):
            np.testing.assert_array_equal(np.array(getattr(big, name))[:, i], np.array(getattr(small, name))[:, 0],
                                          err_msg=name)
    assert n_resets(big) > n  # autoresets happened, at different steps (terminations)
    _, _, te, _ = big.arrays()
    assert 0 < te.sum()


# ============================================================================ 3. Gymnasium conformance
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces(env_id):
    n = 3
    envs = make_vec(env_id, n, **STEADY)
    single = gym.make(env_id, **STEADY)
    n_obs = 9 if "Surface" in env_id else 12
    assert isinstance(envs.single_observation_space, spaces.Box)
    assert envs.single_observation_space == single.observation_space
    assert envs.single_observation_space.shape == (n_obs,)
    assert envs.single_observation_space.dtype == np.float32
    assert envs.single_action_space == spaces.Box(-1.0, 1.0, (2,), dtype=np.float32) == single.action_space
    assert envs.observation_space == batch_space(envs.single_observation_space, n)
    assert envs.observation_space.shape == (n, n_obs) and envs.observation_space.dtype == np.float32
    assert envs.action_space == batch_space(envs.single_action_space, n)
    assert envs.action_space.shape == (n, 2) and envs.action_space.dtype == np.float32
    assert envs.num_envs == n
    assert isinstance(envs.metadata["autoreset_mode"], AutoresetMode)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.render_mode is None


def _check_info_structure(info: dict, n: int, top: bool = True) -> None:
    assert isinstance(info, dict)
    if top:  # every key of the top level has its mask
        assert all("_" + k in info for k in info if not k.startswith("_")), sorted(info)
    for key, value in info.items():
        if key.startswith("_"):
            assert key[1:] in info, key
            assert isinstance(value, np.ndarray) and value.dtype == np.bool_ and value.shape == (n,), key
        elif isinstance(value, dict):  # a nested info (scenario): arrays, inner masks optional
            _check_info_structure(value, n, top=False)
        else:
            assert isinstance(value, np.ndarray) and value.shape == (n,), key


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, "same-step", "disabled", "NextStep", "SameStep"])
def test_step_and_reset_return_types(mode):
    n = 4
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=3, autoreset_mode=mode, **STEADY)
    assert envs.metadata["autoreset_mode"] == as_mode(mode)
    assert isinstance(envs.metadata["autoreset_mode"], AutoresetMode)
    assert StickSlipVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # class default untouched
    obs, info = envs.reset(seed=0)
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32 and obs.shape == (n, 12)
    assert obs in envs.observation_space
    _check_info_structure(info, n)
    assert not info["_mse_pa"].any() and not info["_twist_off"].any()  # not reported after a reset
    assert info["_time_s"].all() and info["_scenario"].all()
    for k in range(3):
        actions = envs.action_space.sample()
        obs, reward, terminated, truncated, info = envs.step(actions)
        assert isinstance(obs, np.ndarray) and obs.dtype == np.float32 and obs.shape == (n, 12)
        assert obs in envs.observation_space
        assert isinstance(reward, np.ndarray) and np.issubdtype(reward.dtype, np.floating) and reward.shape == (n,)
        assert np.all(np.isfinite(reward))
        for flags in (terminated, truncated):
            assert isinstance(flags, np.ndarray) and flags.dtype == np.bool_ and flags.shape == (n,)
        _check_info_structure(info, n)
        step_info = info
        if as_mode(mode) == AutoresetMode.SAME_STEP and k == 2:  # reset at once: the step's info is final_info
            assert not info["_twist_off"].any() and not info["_mse_pa"].any() and info["_time_s"].all()
            assert info["final_obs"].dtype == object and info["final_obs"].shape == (n,)
            assert info["_final_obs"].all() and info["_final_info"].all()
            assert np.stack(info["final_obs"]) in envs.observation_space
            step_info = info["final_info"]
            _check_info_structure(step_info, n)
        assert step_info["_twist_off"].all() and step_info["twist_off"].dtype == np.bool_
        np.testing.assert_array_equal(step_info["_mse_pa"], ~np.isnan(step_info["mse_pa"]))
    assert truncated.all()  # 3 steps of max_episode_steps=3
    envs.close()
    assert envs.closed


def test_reset_determinism_and_seeds():
    n = 3
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=5, randomize=True, **WARM)
    actions = random_actions(6, n, seed=9)
    a = rollout(envs, actions, seed=42)
    b = rollout(envs, actions, seed=42)  # the same env object, reset again
    assert_trajectories_match(a, b)
    c = rollout(StickSlipVectorEnv(num_envs=n, max_episode_steps=5, randomize=True, **WARM), actions, seed=42)
    assert_trajectories_match(a, c)
    # a list of seeds: one per sub-env, the same as the int seed's seed + i
    obs, info = envs.reset(seed=[42, 43, 44])
    np.testing.assert_array_equal(obs, a.obs[0])
    # another seed: other scenarios
    _, info_other = envs.reset(seed=7)
    assert not np.array_equal(info_other["scenario"]["rpm"], info["scenario"]["rpm"])
    # sub-envs of one reset differ (seed + i)
    assert len(set(info["scenario"]["rpm"].tolist())) == n
    # seed None keeps each sub-env's generator going: the next draws differ from a fresh seed
    _, info_none = envs.reset()
    assert not np.array_equal(info_none["scenario"]["rpm"], info_other["scenario"]["rpm"])
    # sub_env_np_randoms: the generators of the sub-envs, seeded as single envs
    envs.reset(seed=5)
    single = gym.make("DrillEnv/StickSlip-v0", randomize=True, **WARM).unwrapped
    single.reset(seed=6)
    assert envs.sub_env_np_randoms[1].bit_generator.state == single.np_random.bit_generator.state


def test_seed_list_with_none_keeps_that_sub_envs_generator():
    n = 3
    kw = dict(randomize=True, **WARM)
    envs = make_vec("DrillEnv/StickSlip-v0", n, max_episode_steps=20, **kw)
    ref = SingleEnvs("DrillEnv/StickSlip-v0", n, 20, **kw)
    actions = random_actions(3, n, seed=0)
    for seed in (0, [10, None, 12], None, [None, None, 3]):
        v_obs, v_infos = vector_reset(envs, seed=seed)
        r_obs, r_infos = ref.reset(seed=seed)
        assert_obs_close(v_obs, r_obs)
        for i in range(n):
            assert_infos_close(v_infos[i], r_infos[i], f"reset {seed} sub-env {i}", info_scales(r_infos))
        for a in actions:
            assert_obs_close(vector_step(envs, a)[0], ref.step(a)[0])


def test_reset_with_seed_none_first_time_is_random():
    envs = StickSlipVectorEnv(num_envs=2, randomize=True, **STEADY)
    _, info1 = envs.reset()
    _, info2 = StickSlipVectorEnv(num_envs=2, randomize=True, **STEADY).reset()
    assert not np.array_equal(info1["scenario"]["rpm"], info2["scenario"]["rpm"])


def test_returned_data_not_reused():
    n = 3
    kw = dict(num_envs=n, max_episode_steps=4, **WARM)
    actions = random_actions(6, n, seed=1)
    ref = rollout(StickSlipVectorEnv(**kw), actions, seed=0)
    envs = StickSlipVectorEnv(**kw)
    obs, info = envs.reset(seed=0)
    previous = []
    for k, a in enumerate(actions):
        # scribble over everything returned so far
        obs[...] = 123.0
        for value in list(info.values()) + list(info["scenario"].values()):
            if isinstance(value, np.ndarray):
                value[...] = 0
        obs, reward, terminated, truncated, info = envs.step(a.copy())
        for arr in previous:
            assert not np.shares_memory(arr, obs)
        np.testing.assert_array_equal(obs, ref.obs[k + 1])
        np.testing.assert_array_equal(reward, ref.rewards[k])
        np.testing.assert_array_equal(terminated, ref.terminated[k])
        np.testing.assert_array_equal(truncated, ref.truncated[k])
        for i in range(n):
            assert_infos_close(flat_vector_info(info, i), ref.infos[k + 1][i], f"info {i} step {k + 1}")
        previous += [obs, reward, terminated, truncated]
        reward[...] = 99.0
        terminated[...] = True
        truncated[...] = True
    # two consecutive steps return different objects
    o1 = envs.step(actions[0])[0]
    o2 = envs.step(actions[1])[0]
    assert o1 is not o2 and not np.shares_memory(o1, o2)
    # modifying the actions passed in afterwards changes nothing
    envs2 = StickSlipVectorEnv(**kw)
    envs2.reset(seed=0)
    a = actions[0].copy()
    envs2.step(a)
    a[...] = -1.0
    np.testing.assert_array_equal(envs2.step(actions[1])[0], ref.obs[2])


# Regression: step() used to keep its returned truncated array and clear it at the next reset.


def test_returned_arrays_not_modified_by_the_next_autoreset():
    # what a step returned stays as returned: collecting the steps' outputs (a rollout buffer)
    # and reading them later gives the values of each step
    n, T = 2, 2
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=T, **STEADY)
    envs.reset(seed=0)
    held, copies = [], []
    for a in random_actions(4, n, seed=0):
        out = envs.step(a)
        held.append(out)
        copies.append(copy.deepcopy(out))
    assert copies[1][3].all()  # truncated at step 2 (and autoreset at step 3)
    for k, (h, c) in enumerate(zip(held, copies)):
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), h[:4], c[:4]):
            np.testing.assert_array_equal(x, y, err_msg=f"{name} returned by step {k + 1}, read after step 4")


def test_returned_truncated_not_modified_by_a_masked_reset():
    envs = StickSlipVectorEnv(num_envs=2, max_episode_steps=1, autoreset_mode="disabled", **STEADY)
    envs.reset(seed=0)
    truncated = envs.step(np.zeros((2, 2)))[3]
    assert truncated.tolist() == [True, True]
    envs.reset(options={"reset_mask": np.array([True, False])})
    assert truncated.tolist() == [True, True]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_every_id(env_id):
    envs = make_vec(env_id, 2, **STEADY)
    assert isinstance(envs.unwrapped, StickSlipVectorEnv)
    assert envs.max_episode_steps == 600  # the episode's 60 s at the default control period
    assert envs.spec.id == env_id
    assert envs.spec.max_episode_steps is None  # a duration, not a registered step count
    expected = {"DrillEnv/StickSlip-v0": ("speed", "full", 0.0), "DrillEnv/StickSlipTorque-v0": ("torque", "full", 0.0),
                "DrillEnv/StickSlipSurface-v0": ("speed", "surface", 0.01)}[env_id]
    assert (envs.control_mode, envs.observe, envs.sensor_noise) == expected
    assert envs.initial_state == "steady"
    # the default vectorization mode picks the vector entry point too
    default = gym.make_vec(env_id, num_envs=2, **STEADY)
    assert isinstance(default.unwrapped, StickSlipVectorEnv)
    # a time limit passed in overrides the spec's
    short = make_vec(env_id, 2, max_episode_steps=2, **STEADY)
    short.reset(seed=0)
    assert not short.step(short.action_space.sample())[3].any()
    assert short.step(short.action_space.sample())[3].all()
    # the registry is left as it was: gym.make still builds the single env
    single = gym.make(env_id)
    assert isinstance(single.unwrapped, StickSlipEnv)
    assert single.unwrapped.control_mode == expected[0]


def test_make_vec_torque_id_matches_single_torque_envs():
    # the spec's kwargs reach both: the torque id's sub-envs are torque-controlled single envs
    vec, _ = compare_with_singles("DrillEnv/StickSlipTorque-v0", n=2, n_steps=4, max_episode_steps=600, seed=0,
                                  **STEADY)
    obs = np.array(vec.obs)
    a = random_actions(4, 2, seed=0)
    np.testing.assert_allclose(obs[1:, :, 3], (0.5 * (a[:, :, 0] + 1.0) * 35e3) / 10e3, rtol=1e-6)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_matches_gymnasium_sync_vector_env(mode):
    # the full info dicts (keys, masks, nested scenario, final_obs/final_info) against
    # Gymnasium's own SyncVectorEnv of single envs
    env_id, n, kw = "DrillEnv/StickSlip-v0", 4, dict(max_episode_steps=6, twist_off_torque_n_m=7000.0, **WARM)
    ours = make_vec(env_id, n, autoreset_mode=mode, **kw)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw)
    assert ours.single_observation_space == sync.single_observation_space
    assert ours.observation_space == sync.observation_space and ours.action_space == sync.action_space

    def compare_info(a: dict, b: dict, where: str, parent_mask=None):
        for key in set(a) | set(b):
            if key.startswith("_"):
                continue
            if key not in b:  # a key no sub-env reported this time: masked out in ours
                assert not a.get("_" + key, parent_mask).any(), f"{where}: {key}"
                continue
            assert key in a, f"{where}: {key} missing"
            mask_a = a.get("_" + key, parent_mask)  # ours: no inner masks in the nested scenario
            np.testing.assert_array_equal(mask_a, b["_" + key], err_msg=f"{where}: mask of {key}")
            if isinstance(b[key], dict):
                compare_info(a[key], b[key], f"{where}[{key}]", mask_a)
            elif key == "final_obs":
                for i in np.flatnonzero(b["_final_obs"]):
                    assert_obs_close(a[key][i], b[key][i])
                assert all(a[key][i] is None for i in np.flatnonzero(~b["_final_obs"]))
            else:
                m = b["_" + key]
                assert a[key].dtype.kind == b[key].dtype.kind, f"{where}: dtype of {key}"
                x, y = a[key][m], b[key][m]
                scale = np.max(np.abs(y[np.isfinite(y)]), initial=0.0) if y.dtype.kind == "f" else 0.0
                np.testing.assert_allclose(x, y, rtol=RTOL, atol=ATOL + RTOL * scale, err_msg=f"{where}: {key}")

    o1, i1 = ours.reset(seed=8)
    o2, i2 = sync.reset(seed=8)
    assert_obs_close(o1, o2)
    compare_info(i1, i2, "reset")
    ended = 0
    for k, a in enumerate(random_actions(20, n, seed=8)):
        r1, r2 = ours.step(a), sync.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), r1[:4], r2[:4]):
            assert x.dtype == y.dtype, name
            if name == "obs":
                assert_obs_close(x, y, err_msg=f"obs step {k + 1}")
            else:
                np.testing.assert_allclose(x, y, rtol=RTOL, atol=ATOL, err_msg=f"{name} step {k + 1}")
        compare_info(r1[4], r2[4], f"step {k + 1}")
        ended += int(np.sum(r1[2] | r1[3]))
    assert ended >= n


def test_dict_info_to_list_gives_the_single_env_infos():
    env_id, n, kw = "DrillEnv/StickSlip-v0", 3, dict(max_episode_steps=3, **STEADY)
    envs = DictInfoToList(make_vec(env_id, n, **kw))
    ref = SingleEnvs(env_id, n, 3, **STEADY)
    _, infos = envs.reset(seed=1)
    _, ref_infos = ref.reset(seed=1)
    assert isinstance(infos, list) and len(infos) == n
    for i in range(n):
        assert "mse_pa" not in infos[i] and "twist_off" not in infos[i]
        assert_infos_close(flat_single_info(infos[i]), ref_infos[i], f"reset of sub-env {i}",
                           info_scales(ref_infos))
    for a in random_actions(5, n, seed=1):
        infos = envs.step(a)[4]
        ref_infos = ref.step(a)[4]
        assert isinstance(infos, list) and len(infos) == n
        for i in range(n):
            assert_infos_close(flat_single_info(infos[i]), ref_infos[i], f"sub-env {i}", info_scales(ref_infos))


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_record_episode_statistics(mode):
    n, T = 3, 4
    kw = dict(max_episode_steps=T, autoreset_mode=mode, twist_off_torque_n_m=7000.0, **WARM)
    actions = random_actions(14, n, seed=1)
    envs = RecordEpisodeStatistics(make_vec("DrillEnv/StickSlip-v0", n, **kw))
    envs.reset(seed=0)
    returns, lengths, fresh = np.zeros(n), np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
    reported = 0
    for a in actions:
        _, reward, terminated, truncated, info = envs.step(a)
        # the expected statistics: NEXT_STEP's autoreset step belongs to no episode
        counted = ~fresh
        returns = np.where(counted, returns + reward, 0.0)
        lengths = np.where(counted, lengths + 1, 0)
        done = terminated | truncated
        if done.any():
            np.testing.assert_array_equal(info["_episode"], done)
            np.testing.assert_allclose(info["episode"]["r"][done], returns[done], rtol=1e-12)
            np.testing.assert_array_equal(info["episode"]["l"][done], lengths[done])
            assert np.all(info["episode"]["l"][done] <= T)
            reported += int(done.sum())
        else:
            assert "episode" not in info
        if mode == AutoresetMode.SAME_STEP:
            returns[done], lengths[done] = 0.0, 0
        else:
            fresh = done
    assert reported >= n
    assert envs.episode_count == reported


def test_normalize_observation_wrapper():
    n = 4
    kw = dict(max_episode_steps=5, **WARM)
    actions = random_actions(12, n, seed=2)
    raw = rollout(make_vec("DrillEnv/StickSlip-v0", n, **kw), actions, seed=0)
    envs = NormalizeObservation(make_vec("DrillEnv/StickSlip-v0", n, **kw))
    obs, _ = envs.reset(seed=0)
    seen = [np.array(raw.obs[0], dtype=np.float64)]
    for k, a in enumerate(actions):
        obs = envs.step(a)[0]
        seen.append(np.array(raw.obs[k + 1], dtype=np.float64))
        assert obs.shape == (n, 12) and np.all(np.isfinite(obs))
        # the wrapper normalises with the running statistics of the raw observations
        rms = envs.obs_rms
        expected = (seen[-1] - rms.mean) / np.sqrt(rms.var + envs.epsilon)
        np.testing.assert_allclose(obs, expected, rtol=1e-4, atol=1e-4)
        assert obs in envs.observation_space
    all_obs = np.concatenate(seen)
    np.testing.assert_allclose(envs.obs_rms.mean, all_obs.mean(axis=0), rtol=1e-3, atol=1e-5)
    # the wrapper accepts NEXT_STEP only: it reads the autoreset mode from the metadata
    with pytest.raises(ValueError, match="NEXT_STEP"):
        NormalizeObservation(make_vec("DrillEnv/StickSlip-v0", n, autoreset_mode="same-step", **kw))


# ============================================================================ 4. autoreset modes
def test_next_step_autoreset_ignores_the_action_of_a_resetting_sub_env():
    n, T = 3, 3
    kw = dict(num_envs=n, max_episode_steps=T, **STEADY)
    base = random_actions(6, n, seed=4)

    def run(action_for_sub_env_0_at_step_4, action_for_sub_env_1_at_step_4=None):
        envs = StickSlipVectorEnv(**kw)
        first_obs, _ = envs.reset(seed=0)
        out = [step_copy(envs, base[0])]
        envs.reset(options={"reset_mask": np.array([False, True, False])})  # sub-env 1 restarts
        out += [step_copy(envs, base[1]), step_copy(envs, base[2])]  # sub-envs 0 and 2 truncate (step 3)
        a = base[3].copy()
        a[0] = action_for_sub_env_0_at_step_4
        a[2] = -a[0]
        if action_for_sub_env_1_at_step_4 is not None:
            a[1] = action_for_sub_env_1_at_step_4
        out.append(step_copy(envs, a))  # step 4: sub-envs 0 and 2 reset, sub-env 1 ends its episode
        out += [step_copy(envs, base[4]), step_copy(envs, base[5])]
        return first_obs, out

    first_obs, a = run([1.0, -1.0])
    _, b = run([-0.3, 0.7])
    for step_a, step_b in zip(a, b, strict=True):
        for x, y in zip(step_a[:4], step_b[:4]):
            np.testing.assert_array_equal(x, y)
        for key, value in step_a[4].items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(value, step_b[4][key], err_msg=key)
    obs, reward, terminated, truncated, info = a[3]
    assert list(a[2][3]) == [True, False, True]  # the truncations of step 3
    # step 4: sub-envs 0 and 2 start over (steady start without randomisation: the first observation)
    np.testing.assert_array_equal(obs[[0, 2]], first_obs[[0, 2]])
    assert reward[0] == reward[2] == 0.0
    assert list(terminated) == [False, False, False] and list(truncated) == [False, True, False]
    assert list(info["_mse_pa"]) == [False, True, False] and list(info["_twist_off"]) == [False, True, False]
    assert info["time_s"][0] == info["time_s"][2] == 0.0
    # then the new episodes count their own steps: 2 steps after step 6
    np.testing.assert_allclose(a[5][4]["time_s"][[0, 2]], [0.2, 0.2])
    # the action of a stepping sub-env (1) at that step does matter
    _, c = run([1.0, -1.0], action_for_sub_env_1_at_step_4=[-1.0, -1.0])
    assert not np.array_equal(c[3][0][1], a[3][0][1])
    np.testing.assert_array_equal(c[3][0][[0, 2]], a[3][0][[0, 2]])


def test_same_step_final_obs_and_info_equal_next_step_final_step():
    n, T, episodes = 3, 4, 3
    kw = dict(num_envs=n, max_episode_steps=T, **WARM)
    same = StickSlipVectorEnv(autoreset_mode=AutoresetMode.SAME_STEP, **kw)
    nxt = StickSlipVectorEnv(autoreset_mode="next-step", **kw)
    actions = random_actions(T * episodes, n, seed=6)
    o_same, _ = same.reset(seed=3)
    o_next, _ = nxt.reset(seed=3)
    np.testing.assert_array_equal(o_same, o_next)
    for k, a in enumerate(actions):
        s_obs, s_r, s_te, s_tr, s_info = same.step(a)
        n_obs, n_r, n_te, n_tr, n_info = nxt.step(a)
        np.testing.assert_array_equal(s_r, n_r)
        np.testing.assert_array_equal(s_te, n_te)
        np.testing.assert_array_equal(s_tr, n_tr)
        if (k + 1) % T:
            assert "final_obs" not in s_info
            np.testing.assert_array_equal(s_obs, n_obs)
            continue
        # the ending step: SAME_STEP returns the reset obs, the final ones in info
        assert s_tr.all()
        np.testing.assert_array_equal(s_info["_final_obs"], [True] * n)
        np.testing.assert_array_equal(s_info["_final_info"], [True] * n)
        np.testing.assert_array_equal(np.stack(s_info["final_obs"]), n_obs)
        for i in range(n):
            assert_infos_close(flat_vector_info(s_info["final_info"], i), flat_vector_info(n_info, i), f"final {i}")
        # ... and NEXT_STEP resets one step later (its action ignored): the same reset
        r_obs, r_r, r_te, r_tr, r_info = nxt.step(-a)
        np.testing.assert_array_equal(s_obs, r_obs)
        assert not r_r.any() and not r_te.any() and not r_tr.any()
        for i in range(n):
            assert_infos_close(flat_vector_info(s_info, i), flat_vector_info(r_info, i), f"reset info {i}")
        assert not s_info["_mse_pa"].any() and not s_info["_twist_off"].any()


def test_same_step_matches_single_envs_with_terminations():
    vec, _ = compare_with_singles("DrillEnv/StickSlip-v0", n=4, n_steps=20, max_episode_steps=5, seed=2,
                                  autoreset_mode="same-step", twist_off_torque_n_m=7000.0, **WARM)
    finals = [f for step in vec.finals for f in step if f is not None]
    assert len(finals) >= 4
    _, _, te, tr = vec.arrays()
    assert len(finals) == int(np.sum(te | tr))


def test_disabled_mode_raises_until_reset_mask():
    n, T = 3, 3
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=T, autoreset_mode="disabled", **WARM)
    ref = SingleEnvs("DrillEnv/StickSlip-v0", n, T, autoreset_mode="disabled", **WARM)
    actions = random_actions(10, n, seed=7)

    def step_both(a):
        v, r = vector_step(envs, a), ref.step(a)
        assert_obs_close(v[0], r[0])
        for x, y in zip(v[1:4], r[1:4]):
            np.testing.assert_allclose(x, y, rtol=RTOL, atol=ATOL)
        for i in range(n):
            assert_infos_close(v[4][i], r[4][i], f"sub-env {i}", info_scales(r[4]))
        return v

    def reset_both(mask):
        v_obs, v_infos = vector_reset(envs, mask=mask)
        r_obs, r_infos = ref.reset(mask=mask)
        assert_obs_close(v_obs, r_obs)  # the sub-envs not reset keep their last obs
        assert all(v_infos[i] == {} for i in range(n) if not mask[i])  # masked out
        for i in range(n):
            assert_infos_close(v_infos[i], r_infos[i], f"reset of sub-env {i}", info_scales(r_infos))

    vector_reset(envs, seed=0)
    ref.reset(seed=0)
    step_both(actions[0])
    reset_both([False, True, False])  # a reset mid-episode: sub-env 1 starts over
    step_both(actions[1])
    tr = step_both(actions[2])[3]
    assert list(tr) == [True, False, True]
    with pytest.raises(RuntimeError, match=r"\[0, 2\]"):
        envs.step(actions[3])
    reset_both([True, False, False])
    with pytest.raises(RuntimeError, match=r"\[2\]"):
        envs.step(actions[3])
    reset_both([False, False, True])
    # the failed steps changed nothing: the sub-envs go on as the single envs
    tr = step_both(actions[3])[3]
    assert list(tr) == [False, True, False]  # sub-env 1: its own 3 steps since its reset
    with pytest.raises(RuntimeError):
        envs.step(actions[4])
    reset_both([False, True, False])
    for a in actions[4:6]:
        step_both(a)


def test_masked_reset_applies_options_to_the_reset_sub_envs_only():
    n, T = 3, 10
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=T, **STEADY)
    ref = SingleEnvs("DrillEnv/StickSlip-v0", n, T, **STEADY)
    actions = random_actions(5, n, seed=5)
    vector_reset(envs, seed=0)
    ref.reset(seed=0)
    for k, a in enumerate(actions):
        if k == 2:
            mask, options = [False, True, False], {"rpm": 90.0, "wob_n": 120e3}
            v_obs, v_infos = vector_reset(envs, options=options, mask=mask)
            r_obs, r_infos = ref.reset(options=options, mask=mask)
            assert_obs_close(v_obs, r_obs)
            assert v_infos[0] == v_infos[2] == {}
            assert v_infos[1]["scenario.rpm"] == 90.0 and v_infos[1]["scenario.wob_n"] == 120e3
            assert_infos_close(v_infos[1], r_infos[1], "masked reset", info_scales(r_infos))
        v, r = vector_step(envs, a), ref.step(a)
        assert_obs_close(v[0], r[0])
        np.testing.assert_allclose(v[1], r[1], rtol=RTOL, atol=ATOL)
        scales = info_scales(r[4])
        for i in range(n):
            assert_infos_close(v[4][i], r[4][i], f"step {k + 1} sub-env {i}", scales)
    assert [v[4][i]["scenario.rpm"] for i in range(n)] == [110.0, 90.0, 110.0]


def test_pickle_and_deepcopy_continue_identically():
    envs = StickSlipVectorEnv(num_envs=2, max_episode_steps=3, sensor_noise=0.01, observe="surface", **WARM)
    envs.reset(seed=0)
    envs.step(np.zeros((2, 2)))
    clones = [pickle.loads(pickle.dumps(envs)), copy.deepcopy(envs)]
    for a in random_actions(5, 2, seed=0):
        out = step_copy(envs, a)
        for clone in clones:
            other = step_copy(clone, a)
            for x, y in zip(out[:4], other[:4]):
                np.testing.assert_array_equal(x, y)


# ============================================================================ 5. time limits per sub-env
def test_time_limit_counts_each_sub_envs_own_steps():
    n, T = 3, 4
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=T, **STEADY)
    ref = SingleEnvs("DrillEnv/StickSlip-v0", n, T, **STEADY)
    actions = random_actions(12, n, seed=3)
    vector_reset(envs, seed=0)
    ref.reset(seed=0)
    truncs = []
    for k, a in enumerate(actions):
        if k == 1:  # sub-env 1 restarts after the first step, sub-env 2 after the second
            vector_reset(envs, mask=[False, True, False])
            ref.reset(mask=[False, True, False])
        if k == 2:
            vector_reset(envs, mask=[False, False, True])
            ref.reset(mask=[False, False, True])
        v, r = vector_step(envs, a), ref.step(a)
        assert_obs_close(v[0], r[0])
        np.testing.assert_array_equal(v[3], r[3])
        truncs.append(v[3])
    truncs = np.array(truncs)
    # steps (1-based) at which each sub-env truncates: T steps, an autoreset step, T steps, ...
    assert [list(np.flatnonzero(col) + 1) for col in truncs.T] == [[4, 9], [5, 10], [6, 11]]


def test_time_limit_after_terminations_at_different_steps():
    # episodes end by termination at different steps; each sub-env truncates after T steps of
    # its own episode (the info's time_s counts the steps since the sub-env's reset)
    n, T = 6, 6
    envs = StickSlipVectorEnv(num_envs=n, max_episode_steps=T, twist_off_torque_n_m=7000.0, **WARM)
    envs.reset(seed=1)
    resetting = np.zeros(n, dtype=bool)
    elapsed = np.zeros(n, dtype=int)
    n_term = n_trunc = 0
    for a in random_actions(40, n, seed=1):
        _, _, te, tr, info = envs.step(a)
        elapsed = np.where(resetting, 0, elapsed + 1)
        steps = np.rint(np.asarray(info["time_s"]) / CONTROL_DT_S).astype(int)
        np.testing.assert_array_equal(steps, elapsed)
        np.testing.assert_array_equal(tr, elapsed >= T)
        assert not te[resetting].any()
        n_term += int(te.sum())
        n_trunc += int(tr.sum())
        resetting = te | tr
    assert n_term >= 3 and n_trunc >= 3


def test_no_time_limit():
    envs = StickSlipVectorEnv(num_envs=2, max_episode_steps=None, episode_s=None, **STEADY)
    assert envs.max_episode_steps is None
    envs.reset(seed=0)
    for a in random_actions(650, 2, seed=0):
        truncated = envs.step(a)[3]
        assert not truncated.any()


def test_time_limit_follows_the_control_period():
    """The default limit is the episode's duration in steps of the control period, as the
    single env's; an explicit max_episode_steps is a further limit (the smaller wins)."""
    assert StickSlipVectorEnv(num_envs=2, control_dt_s=0.02, **STEADY).max_episode_steps == 3000
    assert StickSlipVectorEnv(num_envs=2, episode_s=0.3, **STEADY).max_episode_steps == 3
    assert StickSlipVectorEnv(num_envs=2, max_episode_steps=9, episode_s=0.3, **STEADY).max_episode_steps == 3
    assert StickSlipVectorEnv(num_envs=2, max_episode_steps=2, episode_s=0.3, **STEADY).max_episode_steps == 2


# ============================================================================ 6. errors
@pytest.fixture
def envs3():
    envs = StickSlipVectorEnv(num_envs=3, max_episode_steps=5, **STEADY)
    envs.reset(seed=0)
    return envs


@pytest.mark.parametrize("shape", [(3,), (2,), (3, 3), (4, 2), (2, 3), (3, 2, 1)])
def test_wrong_action_shape(envs3, shape):
    with pytest.raises(ValueError, match="shape"):
        envs3.step(np.zeros(shape, dtype=np.float32))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_the_sub_env(envs3, bad):
    reference = StickSlipVectorEnv(num_envs=3, max_episode_steps=5, **STEADY)
    reference.reset(seed=0)
    a = np.zeros((3, 2), dtype=np.float32)
    a[1, 0] = bad
    with pytest.raises(ValueError, match=r"sub-env\(s\) \[1\]"):
        envs3.step(a)
    a[2, 1] = bad
    with pytest.raises(ValueError, match=r"\[1, 2\]"):
        envs3.step(a)
    # the rejected actions changed nothing
    good = np.full((3, 2), 0.25, dtype=np.float32)
    np.testing.assert_array_equal(envs3.step(good)[0], reference.step(good)[0])


def test_non_numeric_action(envs3):
    with pytest.raises(ValueError):
        envs3.step([["a", "b"]] * 3)


@pytest.mark.parametrize("num_envs", [0, -2, 2.0, "3", True, None])
def test_bad_num_envs(num_envs):
    with pytest.raises(ValueError, match="num_envs"):
        StickSlipVectorEnv(num_envs=num_envs)


def test_num_envs_numpy_int():
    envs = StickSlipVectorEnv(num_envs=np.int64(2), **STEADY)
    assert envs.num_envs == 2 and type(envs.num_envs) is int
    assert envs.reset(seed=0)[0].shape == (2, 12)


@pytest.mark.parametrize("steps", [0, -1, 2.5, True])
def test_bad_max_episode_steps(steps):
    with pytest.raises(ValueError, match="max_episode_steps"):
        StickSlipVectorEnv(num_envs=2, max_episode_steps=steps)


def test_unknown_kwarg_is_a_type_error():
    with pytest.raises(TypeError):
        StickSlipVectorEnv(num_envs=2, not_a_parameter=1.0)
    with pytest.raises(TypeError):
        make_vec("DrillEnv/StickSlip-v0", 2, not_a_parameter=1.0)


def test_bad_single_env_kwarg_value():
    with pytest.raises(ValueError, match="control_mode"):
        StickSlipVectorEnv(num_envs=2, control_mode="position")
    with pytest.raises(ValueError, match="sensor_noise"):
        StickSlipVectorEnv(num_envs=2, sensor_noise=0.1)  # needs observe="surface"


@pytest.mark.parametrize("mode", ["sometimes", "NEXT_STEP", 1, None])
def test_bad_autoreset_mode(mode):
    with pytest.raises(ValueError, match="autoreset_mode"):
        StickSlipVectorEnv(num_envs=2, autoreset_mode=mode)


@pytest.mark.parametrize("render_mode", ["rgb_array", "human"])
def test_render_mode_rejected(render_mode):
    with pytest.raises(ValueError, match="render"):
        StickSlipVectorEnv(num_envs=2, render_mode=render_mode)


def test_step_before_reset():
    envs = StickSlipVectorEnv(num_envs=2, **STEADY)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 2)))
    # a first reset of only some sub-envs is not enough
    envs.reset(seed=0, options={"reset_mask": np.array([True, False])})
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 2)))
    envs.reset(options={"reset_mask": np.array([False, True])})
    assert envs.step(np.zeros((2, 2)))[0].shape == (2, 12)


@pytest.mark.parametrize("mask", [np.array([True, False]), np.array([True, False, True, False]),
                                  np.array([1, 0, 1]), np.array([[True, False, True]]), [1.0, 0.0, 1.0]])
def test_bad_reset_mask(envs3, mask):
    with pytest.raises(ValueError, match="reset_mask"):
        envs3.reset(options={"reset_mask": mask})


@pytest.mark.parametrize("seeds", [[1, 2], [1, 2, 3, 4], []])
def test_wrong_seed_list_length(envs3, seeds):
    with pytest.raises(ValueError, match="seed"):
        envs3.reset(seed=seeds)


def test_bad_reset_option(envs3):
    with pytest.raises(ValueError, match="unknown reset option"):
        envs3.reset(options={"gravity": 1.0})
    with pytest.raises(ValueError, match="damping_ratio"):
        envs3.reset(options={"damping_ratio": 2.0})


def test_step_after_close_is_refused():
    """Issue 25 item 7: a closed native vector env refuses step() with a clear error."""
    import gymnasium as gym
    import numpy as np
    import pytest

    envs = gym.make_vec("DrillEnv/SetPoint-v1", num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    envs.close()
    with pytest.raises(RuntimeError, match="closed"):
        envs.step(np.zeros((2, 2), dtype=np.float32))
