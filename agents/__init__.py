"""Baseline controllers (fixed speed, stiff PI, SoftSpeed, Z-Torque) and trained-policy wrappers.

Every controller implements SB3's predictor protocol
``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``,
so ``stable_baselines3.common.evaluation.evaluate_policy`` and the benchmark score classical
controllers and trained policies with the same code.

| controller | env control_mode | observes | law |
|---|---|---|---|
| :class:`FixedSpeed` | speed | nothing | constant rpm and WOB set points (the drive's stiff PI holds them) |
| :class:`StiffPI` | torque | surface speed | PI, kp = 100 zeta, ki = 2 kp (a conventional stiff drive) |
| :class:`SoftSpeed` | torque | surface speed | PI, ki = omega_0^2 J_td, kp = p zeta, p from the model (Kyllingstad & Nessjoen 2009) |
| :class:`ZTorque` | torque, speed | surface speed, torque | w_cmd = w_set - HP(T)/Z on a stiff speed loop, Z = p zeta from the model (Dwars 2015) |
| :class:`ZTorqueSearched` | torque | surface speed, torque | ZTorque with (Z, kp) searched in simulation on the scenario's string and set points (``agents.gain_search``) |
| :class:`ZTorqueNominal` | torque, speed | surface speed, torque | ZTorque with the gains of the nominal string and set points (not retuned per scenario) |
| :class:`MSEAutodriller` | speed | info: bit position, WOB, TOB, bit speed | a step test over rpm x WOB, then the min-MSE set point within vibration limits (ROP baseline, RGD envs) |
| :class:`SB3Policy` | the model's | the model's | a saved Stable-Baselines3 model (+ VecNormalize) |

Gains come from the env's own string model (``agents.linear``: the modal torsional model,
closed-loop poles and the first-mode damping ratio), or from a scenario's string
(``scenario={"pipe_length_m": .., "damping_ratio": .., "friction_coefficient": ..}``, built
as the env builds it).  When no gain of a tuned controller's grid keeps the sampled loop
stable it raises :class:`TuningError` (``on_infeasible="least-unstable"`` takes the least
unstable gain instead).  The torque-mode controllers need a loop faster than the default
0.1 s: ``gym.make("DrillEnv/StickSlipTorque-v0", control_dt_s=0.02)``.

On the set-point envs (``DrillEnv/SetPoint-v0``, ``DrillEnv/SetPointSurface-v0``; 0.02 s) the
controllers hold the episode's target speed and WOB, read from the observation, when built
with ``rpm=None, wob_n=None`` (the default), and map their commands to the offset / trim
actions of that task.

NumPy only at import time: Stable-Baselines3 (and torch) are imported by ``SB3Policy`` itself.
"""

from .autodriller import AutodrillerConfig, MSEAutodriller
from .base import Controller, nominal_dynamics, resolve_scenario, scenario_simulator, unwrap_env
from .controllers import FixedSpeed, SoftSpeed, StiffPI, TuningError, ZTorque, ZTorqueNominal
from .gain_search import ZTorqueSearched
from .sb3 import SB3Policy

CONTROLLERS = {"fixed-speed": FixedSpeed, "stiff-pi": StiffPI, "soft-speed": SoftSpeed, "z-torque": ZTorque,
               "z-torque-nominal": ZTorqueNominal, "z-torque-searched": ZTorqueSearched}
"""The classical baselines by name (each built as ``cls(env)``)."""

__all__ = ["AutodrillerConfig", "CONTROLLERS", "Controller", "MSEAutodriller", "FixedSpeed", "SB3Policy", "SoftSpeed", "StiffPI", "TuningError",
           "ZTorque", "ZTorqueNominal", "ZTorqueSearched", "nominal_dynamics", "resolve_scenario", "scenario_simulator", "unwrap_env"]
