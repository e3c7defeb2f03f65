"""Gymnasium environments on the reduced-order FE drill string."""

from .stick_slip import StickSlipEnv

__all__ = ["StickSlipEnv"]
