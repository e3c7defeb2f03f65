"""Gymnasium environments on the reduced-order FE drill string: one env class and its
native vector env (both thin layers over :class:`~drill_env.envs.batch.StickSlipBatch`)."""

from .batch import StickSlipBatch
from .params import StickSlipParams
from .stick_slip import StickSlipEnv
from .vector import StickSlipVectorEnv

__all__ = ["StickSlipBatch", "StickSlipEnv", "StickSlipParams", "StickSlipVectorEnv"]
