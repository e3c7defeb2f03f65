"""Gymnasium environments on the reduced-order FE drill string: one env class and its
native vector env (both thin layers over :class:`~drill_env.envs.batch.StickSlipBatch`)."""

from .._numba_cache import install_compile_notice
from .batch import StickSlipBatch
from .params import StickSlipParams
from .stick_slip import StickSlipEnv
from .vector import StickSlipVectorEnv

# say once, as a CompileNotice warning, that the first reset compiles the kernels (cold cache)
install_compile_notice()

__all__ = ["StickSlipBatch", "StickSlipEnv", "StickSlipParams", "StickSlipVectorEnv"]
