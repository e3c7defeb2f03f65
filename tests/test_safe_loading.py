"""Model files are read as data: a crafted SB3 zip or VecNormalize pickle never runs its code
unless the caller opts in (``allow_pickle=True``, ``--trust-pickle``), and the safe loader acts
bit for bit as SB3's own ``cls.load`` on the shipped models."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import drill_env  # noqa: F401  (registers the ids)
from agents import SB3Policy
from agents.model_files import (
    TRUST_PICKLE_ENV,
    ObsNormalization,
    UnsafeFileError,
    described_box,
    load_normalization,
    load_vecnormalize_stats,
    pickle_allowed,
    pickled_global,
    save_vecnormalize_stats,
    trust_pickle_files,
    vecnormalize_beside,
)
from agents.residual import ResidualPolicy, load_policy

MODELS = Path(__file__).resolve().parents[1] / "models"
SHIPPED = {  # zip -> its statistics
    "ppo_SetPoint-v0/model.zip": "ppo_SetPoint-v0/vecnormalize.npz",
    "ppo_StickSlip-v0/best_model.zip": "ppo_StickSlip-v0/best_vecnormalize.npz",
    "ppo_StickSlip-v2/best_model.zip": "ppo_StickSlip-v2/best_vecnormalize.npz",
}
SETPOINT = MODELS / "ppo_SetPoint-v0" / "model.zip"


@pytest.fixture(autouse=True)
def _no_trust_from_the_environment(monkeypatch):
    monkeypatch.delenv(TRUST_PICKLE_ENV, raising=False)


class _Payload:
    """Unpickling this creates ``marker`` (a stand-in for any code a file could run)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


class _CustomPolicy(ActorCriticPolicy):
    """A policy class of the user's own: only unpickling (importing this module) finds it."""


def _observations(n_obs: int, n: int = 6) -> np.ndarray:
    rng = np.random.default_rng(n_obs)
    return (rng.normal(size=(n, n_obs)) * 1.5).astype(np.float32)


def _crafted_zip(tmp_path: Path, source: Path, **entries) -> Path:
    """A copy of ``source`` (with its config.yml) whose ``data`` entries are replaced by the
    given objects, pickled as SB3 stores them (``{":serialized:": base64(pickle)}``)."""
    folder = tmp_path / "crafted"
    folder.mkdir(exist_ok=True)
    shutil.copy(source.parent / "config.yml", folder / "config.yml")
    out = folder / source.name
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            payload = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(payload)
                for key, obj in entries.items():
                    data[key] = {":type:": "<class 'object'>",
                                 ":serialized:": base64.b64encode(pickle.dumps(obj)).decode()}
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    return out


class _BoxEnv(gym.Env):
    """The smallest env of a given Box observation space (to build a VecNormalize around)."""

    def __init__(self, n_obs: int):
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


def _vecnormalize_like(stats: ObsNormalization) -> VecNormalize:
    """SB3's own VecNormalize holding the given statistics."""
    n_obs = stats.obs_shape[0]
    vn = VecNormalize(DummyVecEnv([lambda: _BoxEnv(n_obs)]), norm_obs=stats.norm_obs, norm_reward=stats.norm_reward,
                      clip_obs=stats.clip_obs, clip_reward=stats.clip_reward, gamma=stats.gamma, epsilon=stats.epsilon)
    vn.obs_rms.mean, vn.obs_rms.var, vn.obs_rms.count = stats.obs_mean.copy(), stats.obs_var.copy(), stats.obs_count
    vn.ret_rms.mean, vn.ret_rms.var, vn.ret_rms.count = stats.ret_mean.copy(), stats.ret_var.copy(), stats.ret_count
    vn.training = False
    return vn


# --------------------------------------------------------------------------- the shipped models
@pytest.mark.parametrize("zip_name", sorted(SHIPPED))
def test_shipped_models_act_bit_for_bit_as_sb3_load(zip_name):
    """SB3Policy (read as data) gives exactly SB3's ``PPO.load`` actions, with and without the
    statistics (normalised by SB3's own VecNormalize for the reference)."""
    path, stats_path = MODELS / zip_name, MODELS / SHIPPED[zip_name]
    reference = PPO.load(path, device="cpu")
    policy = SB3Policy(path)
    assert policy.algo == "PPO" and isinstance(policy.model, ActorCriticPolicy)
    assert policy.model.observation_space == reference.observation_space
    assert policy.model.action_space == reference.action_space
    obs = _observations(policy.n_obs)
    np.testing.assert_array_equal(policy.predict(obs)[0], reference.predict(obs, deterministic=True)[0])
    for one in obs[:3]:
        np.testing.assert_array_equal(policy.predict(one)[0], reference.predict(one, deterministic=True)[0])

    normalized = SB3Policy(path, vecnormalize_path=stats_path)
    vn = _vecnormalize_like(load_vecnormalize_stats(stats_path))
    np.testing.assert_array_equal(normalized.vecnormalize.normalize_obs(obs), vn.normalize_obs(obs))
    np.testing.assert_array_equal(normalized.predict(obs)[0],
                                  reference.predict(vn.normalize_obs(obs), deterministic=True)[0])


def test_shipped_model_with_its_env_and_as_residual():
    """With the env it drives (its spaces checked) and through load_policy (the residual over
    z-torque of the SetPoint model): the same network as SB3's load."""
    env = gym.make("DrillEnv/SetPoint-v0", control_mode="torque")
    stats = MODELS / "ppo_SetPoint-v0" / "vecnormalize.npz"
    policy = load_policy(SETPOINT, env, vecnormalize_path=stats)
    assert isinstance(policy, ResidualPolicy)
    reference = PPO.load(SETPOINT, device="cpu")
    obs = _observations(policy.policy.n_obs)
    normed = policy.policy.vecnormalize.normalize_obs(obs)
    np.testing.assert_array_equal(policy.policy.predict(obs)[0], reference.predict(normed, deterministic=True)[0])
    with pytest.raises(ValueError, match="observation space"):
        SB3Policy(SETPOINT, env=gym.make("DrillEnv/StickSlip-v0"))


def test_spaces_are_read_from_the_files_text():
    data = json.loads(zipfile.ZipFile(SETPOINT).read("data"))
    box = described_box(data["observation_space"])
    assert box == PPO.load(SETPOINT, device="cpu").observation_space
    assert described_box({":type:": "<class 'gymnasium.spaces.box.Box'>", "dtype": "float32", "_shape": "[3]",
                          "low": "[0. ... 0.]", "high": "[1. 1. 1.]"}) is None  # summarised: unreadable
    assert described_box({":type:": "<class 'gymnasium.spaces.box.Box'>", "dtype": "object", "_shape": "[1]",
                          "low": "[0]", "high": "[1]"}) is None
    assert pickled_global(data["policy_class"]) == ("stable_baselines3.common.policies", "ActorCriticPolicy")
    assert pickled_global(data["lr_schedule"]) is None  # an object, not a bare reference


# --------------------------------------------------------------------------- crafted zips
def test_crafted_schedule_in_the_zip_never_runs(tmp_path):
    """The audit's case: ``lr_schedule`` holds a pickle with a payload.  SB3's load runs it; the
    safe loader never unpickles the entry and loads the policy as before."""
    marker = tmp_path / "pwned_lr"
    crafted = _crafted_zip(tmp_path, SETPOINT, lr_schedule=_Payload(marker), clip_range=_Payload(marker),
                           _last_obs=_Payload(marker))
    policy = SB3Policy(crafted)
    assert not marker.exists()
    obs = _observations(policy.n_obs)
    np.testing.assert_array_equal(policy.predict(obs)[0], SB3Policy(SETPOINT).predict(obs)[0])
    env = gym.make("DrillEnv/SetPoint-v0", control_mode="torque")
    assert load_policy(crafted, env, vecnormalize_path=MODELS / "ppo_SetPoint-v0" / "vecnormalize.npz")
    assert not marker.exists()
    # the threat is real: SB3's own load runs the payload
    try:
        PPO.load(crafted, device="cpu")
    except Exception:  # noqa: BLE001 - whether it then loads does not matter: the payload ran
        pass
    assert marker.exists()


def test_crafted_space_is_taken_from_the_env(tmp_path):
    """An observation space stored only as a pickle (with a payload): the env's space is used
    (its shape checked against the weights), or, without an env, a clean refusal."""
    marker = tmp_path / "pwned_space"
    source = MODELS / "ppo_StickSlip-v0" / "best_model.zip"
    crafted = _crafted_zip(tmp_path, source, observation_space=_Payload(marker))
    env = gym.make("DrillEnv/StickSlip-v0")
    policy = SB3Policy(crafted, env=env)
    obs = _observations(policy.n_obs)
    np.testing.assert_array_equal(policy.predict(obs)[0], SB3Policy(source).predict(obs)[0])
    with pytest.raises(UnsafeFileError, match="no observation space"):
        SB3Policy(crafted)
    with pytest.raises(ValueError, match="weights"):  # the env's space does not fit the network
        SB3Policy(crafted, env=gym.make("DrillEnv/StickSlip-v2"))
    assert not marker.exists()


def test_crafted_policy_class_is_refused_without_running(tmp_path):
    marker = tmp_path / "pwned_policy"
    crafted = _crafted_zip(tmp_path, SETPOINT, policy_class=_Payload(marker))
    with pytest.raises(UnsafeFileError, match="policy_class.*allow_pickle=True.*--trust-pickle") as info:
        SB3Policy(crafted)
    assert "\n" not in str(info.value)
    assert not marker.exists()
    # a bare reference to something that is no SB3 policy (os.system) is refused too
    refs = _crafted_zip(tmp_path, SETPOINT, policy_class=os.system)
    with pytest.raises(UnsafeFileError, match="not one of the SB3 policies"):
        SB3Policy(refs)
    with pytest.raises(UnsafeFileError):
        load_policy(crafted, gym.make("DrillEnv/SetPoint-v0", control_mode="torque"))
    assert not marker.exists()


def test_policy_kwargs_pickles_are_read_as_data_only(tmp_path):
    """policy_kwargs naming torch classes (activation_fn=nn.Tanh) load without unpickling; any
    call in the pickle, or a name outside torch's activations and optimizers, is refused."""
    import torch

    marker = tmp_path / "pwned_kwargs"
    reference = PPO.load(SETPOINT, device="cpu")
    plain = dict(reference.policy_kwargs, activation_fn=torch.nn.Tanh, optimizer_class=torch.optim.Adam)
    policy = SB3Policy(_crafted_zip(tmp_path, SETPOINT, policy_kwargs=plain))
    assert policy.model.activation_fn is torch.nn.Tanh
    for bad in (dict(plain, activation_fn=_Payload(marker)), dict(plain, activation_fn=os.system)):
        with pytest.raises(UnsafeFileError, match="policy_kwargs"):
            SB3Policy(_crafted_zip(tmp_path, SETPOINT, policy_kwargs=bad))
    assert not marker.exists()


def test_custom_policy_class_loads_only_with_the_opt_in(tmp_path, monkeypatch):
    """A user's own policy class needs unpickling: refused by default, loaded by SB3's load
    with ``allow_pickle=True`` or the environment variable the CLIs' --trust-pickle set."""
    crafted = _crafted_zip(tmp_path, SETPOINT, policy_class=_CustomPolicy)
    with pytest.raises(UnsafeFileError, match="_CustomPolicy"):
        SB3Policy(crafted)
    trusted = SB3Policy(crafted, allow_pickle=True)
    assert type(trusted.model) is _CustomPolicy
    obs = _observations(trusted.n_obs)
    np.testing.assert_array_equal(trusted.predict(obs)[0], SB3Policy(SETPOINT).predict(obs)[0])
    with trust_pickle_files():
        assert os.environ[TRUST_PICKLE_ENV] == "1"
        assert type(SB3Policy(crafted).model) is _CustomPolicy
    assert TRUST_PICKLE_ENV not in os.environ  # restored
    with pytest.raises(UnsafeFileError):
        SB3Policy(crafted, allow_pickle=False)


# --------------------------------------------------------------------------- VecNormalize files
def test_crafted_vecnormalize_pickle_is_refused_without_unpickling(tmp_path):
    marker = tmp_path / "pwned_vecnormalize"
    for name in ("vecnormalize.pkl", "vecnormalize.npz"):  # the name does not matter, the content does
        crafted = tmp_path / name
        crafted.write_bytes(pickle.dumps(_Payload(marker)))
        with pytest.raises(UnsafeFileError, match="vecnormalize_path.*--trust-pickle") as info:
            SB3Policy(SETPOINT, vecnormalize_path=crafted)
        assert "\n" not in str(info.value)
        assert not marker.exists()
    # an .npz whose arrays hold objects: numpy refuses them (allow_pickle=False)
    stats = load_vecnormalize_stats(MODELS / "ppo_SetPoint-v0" / "vecnormalize.npz")
    arrays = dict(stats.arrays(), obs_mean=np.array([_Payload(marker)], dtype=object))
    np.savez(tmp_path / "objects.npz", **arrays)
    with pytest.raises(ValueError, match="holds no VecNormalize statistics"):
        SB3Policy(SETPOINT, vecnormalize_path=tmp_path / "objects.npz")
    assert not marker.exists()


def test_legit_vecnormalize_pickle_with_the_opt_in(tmp_path):
    """A run saved before the .npz (only vecnormalize.pkl): loaded with allow_pickle=True, the
    same normalisation as SB3's; converted once, loaded without it."""
    stats = load_vecnormalize_stats(MODELS / "ppo_SetPoint-v0" / "vecnormalize.npz")
    vn = _vecnormalize_like(stats)
    vn.save(str(tmp_path / "vecnormalize.pkl"))
    with pytest.raises(UnsafeFileError):
        load_normalization(tmp_path / "vecnormalize.pkl")
    loaded = load_normalization(tmp_path / "vecnormalize.pkl", allow_pickle=True)
    obs = _observations(16) * 4  # some clipped
    np.testing.assert_array_equal(loaded.normalize_obs(obs), vn.normalize_obs(obs))
    policy = SB3Policy(SETPOINT, vecnormalize_path=tmp_path / "vecnormalize.pkl", allow_pickle=True)
    np.testing.assert_array_equal(policy.predict(obs)[0],
                                  SB3Policy(SETPOINT, vecnormalize_path=MODELS / "ppo_SetPoint-v0" /
                                            "vecnormalize.npz").predict(obs)[0])
    from agents.model_files import convert_vecnormalize

    out = convert_vecnormalize(tmp_path / "vecnormalize.pkl")
    assert out == str(tmp_path / "vecnormalize.npz")
    np.testing.assert_array_equal(load_vecnormalize_stats(out).normalize_obs(obs), vn.normalize_obs(obs))


def test_stats_files_are_checked():
    stats = load_vecnormalize_stats(MODELS / "ppo_SetPoint-v0" / "vecnormalize.npz")
    with pytest.raises(ValueError, match="obs_var"):
        ObsNormalization(**dict(_fields(stats), obs_var=-stats.obs_var))
    with pytest.raises(ValueError, match="clip_obs"):
        ObsNormalization(**dict(_fields(stats), clip_obs=float("nan")))
    with pytest.raises(TypeError, match="allow_pickle"):
        pickle_allowed("yes")
    with pytest.raises(ValueError, match="VecNormalize statistics for observations"):
        SB3Policy(MODELS / "ppo_StickSlip-v0" / "best_model.zip", vecnormalize_path=MODELS / "ppo_SetPoint-v0" /
                  "vecnormalize.npz")


def _fields(stats: ObsNormalization) -> dict:
    return {k: getattr(stats, k) for k in ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count",
                                           "clip_obs", "clip_reward", "epsilon", "gamma", "norm_obs", "norm_reward")}


def test_save_writes_data_only(tmp_path):
    """save_vecnormalize_stats writes plain arrays (loadable with allow_pickle=False), and the
    training callback writes them beside its pickle."""
    from training.callbacks import SaveVecNormalize

    stats = load_vecnormalize_stats(MODELS / "ppo_StickSlip-v0" / "best_vecnormalize.npz")
    vn = _vecnormalize_like(stats)
    path = save_vecnormalize_stats(vn, tmp_path / "stats")
    assert path.endswith("stats.npz")
    with np.load(path, allow_pickle=False) as npz:
        assert all(npz[k].dtype != object for k in npz.files)
    obs = _observations(12)
    np.testing.assert_array_equal(load_vecnormalize_stats(path).normalize_obs(obs), vn.normalize_obs(obs))

    class _Model:
        def get_vec_normalize_env(self):
            return vn

    callback = SaveVecNormalize(tmp_path / "best_vecnormalize.pkl")
    callback.model = _Model()
    callback._on_step()
    assert (tmp_path / "best_vecnormalize.pkl").is_file()
    np.testing.assert_array_equal(load_vecnormalize_stats(tmp_path / "best_vecnormalize.npz").normalize_obs(obs),
                                  vn.normalize_obs(obs))


def test_statistics_beside_a_model(tmp_path):
    """.npz before .pkl; a best model's own statistics before the final model's."""
    zip_path = tmp_path / "best_model.zip"
    assert vecnormalize_beside(zip_path) is None
    (tmp_path / "vecnormalize.pkl").write_bytes(b"")
    assert vecnormalize_beside(zip_path) == str(tmp_path / "vecnormalize.pkl")
    (tmp_path / "vecnormalize.npz").write_bytes(b"")
    assert vecnormalize_beside(zip_path) == str(tmp_path / "vecnormalize.npz")
    (tmp_path / "best_vecnormalize.pkl").write_bytes(b"")
    assert vecnormalize_beside(zip_path) == str(tmp_path / "best_vecnormalize.pkl")
    assert vecnormalize_beside(tmp_path / "model.zip") == str(tmp_path / "vecnormalize.npz")


# --------------------------------------------------------------------------- the CLIs
def _old_run(tmp_path: Path, marker: Path | None = None) -> Path:
    """A copy of the shipped SetPoint run with only a vecnormalize.pkl (legit, or with a payload)."""
    run = tmp_path / "run"
    run.mkdir(parents=True)
    shutil.copy(SETPOINT, run / "model.zip")
    shutil.copy(SETPOINT.parent / "config.yml", run / "config.yml")
    if marker is None:
        stats = load_vecnormalize_stats(SETPOINT.parent / "vecnormalize.npz")
        _vecnormalize_like(stats).save(str(run / "vecnormalize.pkl"))
    else:
        (run / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    return run / "model.zip"


def test_evaluate_refuses_pickles_in_one_line_and_trusts_on_request(tmp_path, capsys):
    from training.evaluate import main

    marker = tmp_path / "pwned_cli"
    crafted = _old_run(tmp_path / "a", marker)
    args = ["--controllers", "--scenario", "rpm=110", "--seeds", "1", "--duration-s", "1.0", "--settle-s", "0.5",
            "--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as info:
        main(["--model", str(crafted), *args])
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and "vecnormalize.pkl" in err and "--trust-pickle" in err, err
    assert len(err.splitlines()) == 1, err
    assert not marker.exists()
    legit = _old_run(tmp_path / "b")
    assert main(["--model", str(legit), "--trust-pickle", "--json", *args]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {row["status"] for row in out["rows"]} == {"ok"}
    assert "model:run/model" in {row["controller"] for row in out["rows"]}
    assert TRUST_PICKLE_ENV not in os.environ


def test_rop_benchmark_refuses_a_crafted_model_in_one_line(tmp_path, capsys):
    from training.rop_benchmark import main

    marker = tmp_path / "pwned_rop"
    crafted = _crafted_zip(tmp_path, MODELS / "ppo_StickSlip-v2" / "best_model.zip", policy_class=_Payload(marker))
    shutil.copy(MODELS / "ppo_StickSlip-v2" / "best_vecnormalize.npz", crafted.parent)
    code = main(["--baselines", "--model", str(crafted), "--seeds", "1", "--settle-s", "0.5", "--hold-s", "0.5",
                 "--control-dt-s", "0.1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "policy_class" in err and "--trust-pickle" in err and len(err.splitlines()) == 1, err
    assert not marker.exists()


# --------------------------------------------------------------------------- every algorithm
def _algorithms():
    import sb3_contrib
    import stable_baselines3 as sb3

    return [("PPO", sb3.PPO, {}), ("A2C", sb3.A2C, {}), ("SAC", sb3.SAC, {"buffer_size": 100}),
            ("TD3", sb3.TD3, {"buffer_size": 100}), ("TD3", sb3.DDPG, {"buffer_size": 100}),
            ("TQC", sb3_contrib.TQC, {"buffer_size": 100}), ("TRPO", sb3_contrib.TRPO, {}),
            ("PPO", sb3.PPO, {"use_sde": True})]


@pytest.mark.parametrize("expected, cls, kwargs", _algorithms(),
                         ids=[f"{c.__name__}{'-sde' if k.get('use_sde') else ''}" for _, c, k in _algorithms()])
def test_every_algorithm_loads_as_its_own_load(tmp_path, expected, cls, kwargs):
    """A saved model of each algorithm (untrained: the weights are what they are) acts as its
    ``cls.load`` does, bit for bit, and is named as SB3's load in turn names it (DDPG's zips
    are TD3's: the same policy, TD3 tried first)."""
    model = cls("MlpPolicy", DummyVecEnv([lambda: _BoxEnv(5)]), seed=0, device="cpu",
                policy_kwargs={"net_arch": [8, 8]}, **kwargs)
    model.save(tmp_path / "model")
    policy = SB3Policy(tmp_path / "model.zip")
    assert policy.algo == expected
    obs = _observations(5)
    np.testing.assert_array_equal(policy.predict(obs)[0],
                                  cls.load(tmp_path / "model.zip", device="cpu").predict(obs, deterministic=True)[0])
