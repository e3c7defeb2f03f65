"""training/train.py: hyperparameter parsing, failure messages and short end-to-end runs.

The smoke runs train for a few hundred steps (episodes cut to 100 steps with
``max_episode_steps`` so that evaluations are quick); they check the outputs, not learning.
"""

from __future__ import annotations


import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO, SAC, TD3  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

import drill_env  # noqa: E402,F401  (registers the ids)
from training import train as tr  # noqa: E402

ENV_ID = "DrillEnv/StickSlip-v0"
ENV_NAME = "DrillEnv_StickSlip-v0"
SHORT = {"max_episode_steps": 100}


# --------------------------------------------------------------------------- parsing
def test_overrides_parse_numbers_lists_dicts():
    got = tr.parse_overrides([
        "learning_rate=3e-4", "gamma=0.995", "n_steps=64", "net=[64, 64]", "tup=(1, 2)",
        "policy_kwargs=dict(net_arch=dict(pi=[32], vf=[32]), log_std_init=-0.5)",
        "m={a: 1, b: [2, 3]}", "flag=true", "other=False", "nothing=None", "policy=MlpPolicy",
        "lr=lin_3.0e-4", "ent_coef=auto", "expr=a=b",
    ])
    assert got["learning_rate"] == pytest.approx(3e-4) and isinstance(got["learning_rate"], float)
    assert got["gamma"] == 0.995
    assert got["n_steps"] == 64 and isinstance(got["n_steps"], int)
    assert got["net"] == [64, 64]
    assert got["tup"] == (1, 2)
    assert got["policy_kwargs"] == {"net_arch": {"pi": [32], "vf": [32]}, "log_std_init": -0.5}
    assert got["m"] == {"a": 1, "b": [2, 3]}
    assert got["flag"] is True and got["other"] is False and got["nothing"] is None
    assert got["policy"] == "MlpPolicy" and got["lr"] == "lin_3.0e-4" and got["ent_coef"] == "auto"
    assert got["expr"] == "a=b"  # split on the first '=' only
    assert tr.parse_overrides({"n_steps": 8}) == {"n_steps": 8}
    with pytest.raises(ValueError, match="key=value"):
        tr.parse_overrides(["no_equals_sign"])


def test_policy_kwargs_resolve_torch_names():
    kwargs = tr.parse_mapping("policy_kwargs",
                              "dict(activation_fn=nn.ReLU, net_arch=[32, 32], optimizer_class=th.optim.AdamW)")
    assert kwargs == {"activation_fn": torch.nn.ReLU, "net_arch": [32, 32], "optimizer_class": torch.optim.AdamW}
    # a YAML mapping with the name as a string works too
    assert tr.parse_mapping("policy_kwargs", {"activation_fn": "nn.Tanh"}) == {"activation_fn": torch.nn.Tanh}
    with pytest.raises(ValueError):
        tr.parse_mapping("policy_kwargs", "dict(activation_fn=nn.Module)")  # not on the list
    with pytest.raises(ValueError, match="mapping"):
        tr.parse_mapping("policy_kwargs", "[64, 64]")


def test_overrides_never_execute_code(tmp_path):
    sentinel = tmp_path / "pwned"
    attacks = [
        f"__import__('pathlib').Path({str(sentinel)!r}).touch()",
        f"open({str(sentinel)!r}, 'w')",
        f"dict(x=__import__('pathlib').Path({str(sentinel)!r}).touch())",
        "(lambda: 1)()",
        "().__class__.__base__.__subclasses__()",
        "__import__('os')",
        "[1] * 10",
        "dict(**{'a': 1})",
    ]
    for text in attacks:
        value = tr.parse_value(text)
        assert value == text, f"{text!r} was not kept as a string: {value!r}"
        with pytest.raises(ValueError):
            tr.safe_literal(text)
        with pytest.raises(ValueError):
            tr.parse_mapping("policy_kwargs", text)
    assert not sentinel.exists()
    # a dict-valued hyperparameter that holds code is an error before anything is built
    with pytest.raises(ValueError, match="unsupported expression"):
        tr.train("ppo", ENV_ID, n_timesteps=64, hyperparams=[f"policy_kwargs={attacks[0]}"],
                 log_folder=tmp_path / "logs", verbose=0, progress_bar=False)
    assert not sentinel.exists()
    assert not (tmp_path / "logs").exists()


# --------------------------------------------------------------------------- failures
def test_unknown_algo_fails_clearly(tmp_path):
    with pytest.raises(ValueError, match=r"unknown algorithm 'dqn'.*ppo, sac, td3"):
        tr.train("dqn", ENV_ID, log_folder=tmp_path)
    with pytest.raises(SystemExit) as exc:
        tr.main(["--algo", "dqn", "--env", ENV_ID, "--log-folder", str(tmp_path)])
    assert exc.value.code == 2  # argparse: invalid choice
    assert not any(tmp_path.iterdir())


def test_tqc_needs_sb3_contrib(tmp_path):
    try:
        import sb3_contrib  # noqa: F401
    except ImportError:
        with pytest.raises(ValueError, match="sb3-contrib"):
            tr.train("tqc", ENV_ID, log_folder=tmp_path)
        assert "tqc" not in tr.available_algos()
    else:
        assert "tqc" in tr.available_algos()


def test_unknown_env_id_fails_clearly(tmp_path):
    with pytest.raises(ValueError, match=r"unknown env id 'DrillEnv/NoSuchEnv-v0'.*DrillEnv/StickSlip-v0"):
        tr.train("ppo", "DrillEnv/NoSuchEnv-v0", n_timesteps=64, log_folder=tmp_path)
    with pytest.raises(SystemExit, match="unknown env id"):
        tr.main(["--algo", "ppo", "--env", "NoSuchEnv-v9", "-n", "64", "--log-folder", str(tmp_path)])
    assert not any(tmp_path.iterdir())


def test_unknown_hyperparameter_fails_clearly(tmp_path):
    with pytest.raises(ValueError, match=r"unknown hyperparameter\(s\) \['n_stepz'\] for PPO"):
        tr.train("ppo", ENV_ID, n_timesteps=64, hyperparams={"n_stepz": 8}, log_folder=tmp_path)
    with pytest.raises(ValueError, match="set by the script"):
        tr.train("ppo", ENV_ID, n_timesteps=64, hyperparams={"seed": 3}, log_folder=tmp_path)
    with pytest.raises(ValueError, match="learning_rate"):
        tr.train("ppo", ENV_ID, n_timesteps=64, hyperparams=["learning_rate=fast"], log_folder=tmp_path)
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- hyperparameter files
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_hyperparameter_files(algo):
    cls = tr.algo_class(algo)
    table = yaml.safe_load((tr.HYPERPARAMS_DIR / f"{algo}.yml").read_text())
    assert "default" in table and ENV_ID in table
    for key, entry in table.items():
        assert key == "default" or key in gym.registry, key
        for name, value in entry.items():
            if name in ("learning_rate", "gamma", "tau", "gae_lambda", "n_timesteps", "noise_std"):
                assert isinstance(value, (int, float)), f"{algo}.yml {key}.{name} = {value!r} is not a number"
        assert {"n_timesteps", "policy", "n_envs"} <= set(entry)
        algo_keys = set(entry) - set(tr._SCRIPT_KEYS)
        assert algo_keys <= set(tr.inspect.signature(cls.__init__).parameters), (algo, key)
        if "policy_kwargs" in entry:
            assert isinstance(tr.parse_mapping("policy_kwargs", entry["policy_kwargs"]), dict)
    # an id that is not listed gets the default entry
    _, used_key = tr.load_hyperparams(algo, "DrillEnv/SomethingElse-v0")
    assert used_key == "default"


def test_load_hyperparams_reads_dotless_exponents(tmp_path):
    path = tmp_path / "ppo.yml"
    path.write_text("default:\n  learning_rate: 3e-4\n  n_steps: '64'\n  policy: MlpPolicy\n")
    entry, key = tr.load_hyperparams("ppo", ENV_ID, path)
    assert key == "default" and entry["learning_rate"] == pytest.approx(3e-4) and entry["n_steps"] == 64


def test_next_run_folder(tmp_path):
    algo_dir = tmp_path / "ppo"
    assert tr._next_run_dir(algo_dir, ENV_NAME).name == f"{ENV_NAME}_1"
    (algo_dir / f"{ENV_NAME}_7").mkdir()
    (algo_dir / "Other-v0_9").mkdir()
    assert tr._next_run_dir(algo_dir, ENV_NAME).name == f"{ENV_NAME}_8"


# --------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """A 256-step PPO run through the command line (2 envs, evaluation every 100 steps)."""
    log_folder = tmp_path_factory.mktemp("logs")
    run = tr.main(["--algo", "ppo", "--env", ENV_ID, "--n-timesteps", "256", "--n-envs", "2", "--seed", "3",
                   "--hyperparams", "n_steps=64", "batch_size=64", "n_epochs=2",
                   "policy_kwargs=dict(net_arch=[16, 16])",
                   "--env-kwargs", "max_episode_steps=100",
                   "--eval-freq", "100", "--eval-episodes", "1", "--save-freq", "128",
                   "--log-folder", str(log_folder), "--no-progress-bar", "--verbose", "0"])
    return log_folder, run


def test_ppo_smoke_run_writes_outputs(ppo_run):
    log_folder, run = ppo_run
    assert run == log_folder / "ppo" / f"{ENV_NAME}_1"
    for name in (f"{ENV_NAME}.zip", "best_model.zip", "vecnormalize.pkl", "best_vecnormalize.pkl",
                 "vecnormalize.npz", "best_vecnormalize.npz", "evaluations.npz", "config.yml", "progress.csv",
                 "0.monitor.csv", "1.monitor.csv"):
        assert (run / name).is_file(), name
    assert list(run.glob("events.out.tfevents.*")), "no tensorboard event file"
    assert list((run / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((run / "checkpoints").glob("rl_model_vecnormalize_*_steps.pkl"))

    evals = np.load(run / "evaluations.npz")
    assert list(evals["timesteps"]) == [100, 200]  # every 100 steps of the 2 envs together
    assert evals["results"].shape == (2, 1) and np.all(evals["ep_lengths"] == 100)

    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["algo"] == "ppo" and config["env_id"] == ENV_ID and config["seed"] == 3
    hp = config["hyperparams"]
    assert hp["n_timesteps"] == 256 and hp["n_envs"] == 2 and hp["n_steps"] == 64 and hp["batch_size"] == 64
    assert hp["policy_kwargs"] == {"net_arch": [16, 16]}  # the value as parsed
    assert hp["normalize"] is True and hp["env_kwargs"] == {"randomize": True, "max_episode_steps": 100}
    assert hp["gamma"] == 0.99  # from ppo.yml
    assert config["hyperparams_source"]["entry"] == ENV_ID
    assert config["command"].startswith("python -m training.train --algo ppo") and "n_steps=64" in config["command"]
    assert config["result"]["status"] == "finished" and config["result"]["timesteps"] == 256


def test_ppo_smoke_model_reloads_and_predicts(ppo_run):
    _, run = ppo_run
    model = PPO.load(run / f"{ENV_NAME}.zip", device="cpu")
    assert model.n_steps == 64 and model.batch_size == 64
    venv = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(ENV_ID)]))
    venv.training, venv.norm_reward = False, False
    obs = venv.reset()
    assert venv.obs_rms.count > 256  # statistics of the training run, not a fresh start
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 2)
    assert venv.action_space.contains(action[0].astype(np.float32))
    venv.step(action)
    best = PPO.load(run / "best_model.zip", device="cpu")
    assert best.predict(obs, deterministic=True)[0].shape == (1, 2)
    venv.close()


def test_ppo_smoke_model_in_sb3policy(ppo_run):
    """The saved run drives the env through agents.SB3Policy (the benchmark's interface)."""
    agents = pytest.importorskip("agents")
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    _, run = ppo_run
    env = Monitor(gym.make(ENV_ID, max_episode_steps=20))
    policy = agents.SB3Policy(run / f"{ENV_NAME}.zip", env=env, vecnormalize_path=run / "vecnormalize.npz")
    assert policy.algo == "PPO" and policy.observes_downhole
    mean, _ = evaluate_policy(policy, env, n_eval_episodes=1)
    assert np.isfinite(mean)
    env.close()


@pytest.mark.filterwarnings("ignore:rich is experimental")
@pytest.mark.parametrize("algo, cls", [("sac", SAC), ("td3", TD3)])
def test_off_policy_smoke_run(tmp_path, algo, cls):
    run = tr.train(algo, ENV_ID, n_timesteps=200, seed=1,
                   hyperparams={"learning_starts": 50, "buffer_size": 1000, "batch_size": 32,
                                "policy_kwargs": "dict(net_arch=[16, 16])"},
                   env_kwargs=SHORT, eval_freq=100, eval_episodes=1, save_freq=0,
                   log_folder=tmp_path, progress_bar=True, verbose=0)
    assert run == tmp_path / algo / f"{ENV_NAME}_1"
    for name in (f"{ENV_NAME}.zip", "best_model.zip", "vecnormalize.pkl", "vecnormalize.npz", "evaluations.npz",
                 "config.yml"):
        assert (run / name).is_file(), name
    assert list(run.glob("events.out.tfevents.*"))
    assert not (run / "checkpoints").exists()  # save_freq=0
    assert list(np.load(run / "evaluations.npz")["timesteps"]) == [100, 200]
    model = cls.load(run / f"{ENV_NAME}.zip", device="cpu")
    assert model.learning_starts == 50 and model.buffer_size == 1000
    if algo == "td3":
        assert model.action_noise is not None  # noise_type / noise_std of td3.yml
    venv = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(ENV_ID)]))
    venv.training = False
    assert venv.norm_reward is False  # sac.yml / td3.yml: observations only
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert venv.action_space.contains(action[0].astype(np.float32))
    venv.close()
    # the next run goes to the next folder
    assert tr._next_run_dir(tmp_path / algo, ENV_NAME).name == f"{ENV_NAME}_2"


def test_cli_help_lists_options(capsys):
    with pytest.raises(SystemExit) as exc:
        tr.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for option in ("--algo", "--env", "--n-timesteps", "--n-envs", "--seed", "--hyperparams", "--eval-freq",
                   "--eval-episodes", "--save-freq", "--log-folder", "--no-progress-bar", "--device", "--vec-env"):
        assert option in out


# --------------------------------------------------------------------------- output, RL Zoo layer
def test_planned_timesteps_closed_form():
    from types import SimpleNamespace

    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

    from training.callbacks import planned_timesteps

    # the default PPO run: 8 envs x 512 steps per rollout, 600000 asked -> 147 rollouts
    assert planned_timesteps(SimpleNamespace(n_envs=8, n_steps=512), 600_000) == 147 * 4096 == 602_112
    assert planned_timesteps(SimpleNamespace(n_envs=8, n_steps=512), 4096) == 4096
    sac = SimpleNamespace(n_envs=2, train_freq=TrainFreq(3, TrainFrequencyUnit.STEP))
    assert planned_timesteps(sac, 100) == 17 * 6
    episodic = SimpleNamespace(n_envs=1, train_freq=TrainFreq(1, TrainFrequencyUnit.EPISODE))
    assert planned_timesteps(episodic, 100) == 100  # not known in advance


def test_quiet_output_and_progress_total(tmp_path, capsys):
    """verbose=1: a start line, ten compact lines whose total is the steps that run (100 asked,
    rollouts of 2 x 32 -> 128), a final line, no SB3 tables; verbose=2 adds the tables."""
    common = dict(n_timesteps=100, n_envs=2, hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1,
                                                          "policy_kwargs": "dict(net_arch=[8])"},
                  env_kwargs=SHORT, eval_freq=64, eval_episodes=1, save_freq=0, progress_bar=False)
    run = tr.train("ppo", ENV_ID, log_folder=tmp_path / "a", verbose=1, **common)
    out = capsys.readouterr().out.splitlines()
    assert yaml.safe_load((run / "config.yml").read_text())["result"]["timesteps"] == 128
    progress = [line for line in out if " steps/s " in line and "SSI" in line]
    assert 1 <= len(progress) <= 11 and progress[-1].lstrip().startswith("128/128 steps"), out
    assert all(line.split("/")[1].startswith("128 steps") for line in progress)
    assert not any(line.startswith("|") for line in out)  # no SB3 table rows
    assert len(out) <= 14, out
    tr.train("ppo", ENV_ID, log_folder=tmp_path / "b", verbose=2, **common)
    tables = capsys.readouterr().out
    assert "| time/" in tables and "| env/" in tables and "stick_slip_severity" in tables
    tr.train("ppo", ENV_ID, log_folder=tmp_path / "c", verbose=0, **common)
    assert capsys.readouterr().out == ""


def test_residual_entry_through_zoo_layer(tmp_path):
    """The set-point entry (vec_env_wrapper: residual over Z-Torque) trains through the RL Zoo
    layer; config.yml carries the residual keys that agents.residual.load_policy reads; the
    older key 'residual' gives the same wrapper."""
    agents = pytest.importorskip("agents")
    from agents.residual import ResidualPolicy, load_policy

    sp = "DrillEnv/SetPoint-v0"
    common = dict(n_timesteps=32, n_envs=2, env_kwargs=SHORT, eval_freq=0, save_freq=0, progress_bar=False,
                  verbose=0)
    run = tr.train("ppo", sp, log_folder=tmp_path, hyperparams={"n_steps": 16, "batch_size": 32, "n_epochs": 1},
                   **common)
    hp = yaml.safe_load((run / "config.yml").read_text())["hyperparams"]
    assert hp["residual"] == "z-torque" and hp["residual_scale"] == [0.1, 1.0]
    assert hp["env_kwargs"] == {"control_mode": "torque", "max_episode_steps": 100}
    env = gym.make(sp, control_mode="torque")
    policy = load_policy(run / "DrillEnv_SetPoint-v0.zip", env, vecnormalize_path=run / "vecnormalize.npz")
    assert isinstance(policy, ResidualPolicy) and policy.scale.tolist() == [0.1, 1.0]
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(policy.predict(obs)[0])
    # the older keys: residual / residual_scale in the overrides, over the torque-mode stick-slip id
    run2 = tr.train("ppo", "DrillEnv/StickSlipTorque-v0", log_folder=tmp_path, hyperparams={
        "n_steps": 16, "batch_size": 32, "n_epochs": 1, "residual": "soft-speed", "residual_scale": "(0.2, 0.5)"},
        **common)
    hp2 = yaml.safe_load((run2 / "config.yml").read_text())["hyperparams"]
    assert hp2["vec_env_wrapper"] == [{"agents.residual.residual_vec_env": {"base": "soft-speed",
                                                                            "scale": [0.2, 0.5]}}]
    assert PPO.load(run2 / "DrillEnv_StickSlipTorque-v0.zip", device="cpu").observation_space.shape[0] == \
        gym.make(ENV_ID).observation_space.shape[0] + 2
    env.close()


def test_named_classes_must_come_from_trusted_packages(tmp_path):
    """RL Zoo imports the classes an entry names (callback, wrappers): overrides cannot name
    anything outside the project and the SB3 family."""
    for key, value in (("callback", "subprocess.Popen"), ("vec_env_wrapper", "[{'os.system': {}}]"),
                       ("env_wrapper", "builtins.exec")):
        with pytest.raises(ValueError, match=key):
            tr.train("ppo", ENV_ID, n_timesteps=64, hyperparams=[f"{key}={value}"], log_folder=tmp_path)
    assert not any(tmp_path.iterdir())
