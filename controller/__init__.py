"""Control in plain numpy: RBF network, the RBF-SMC law, baselines, guidance, allocation.

Never imports pythonfmu or fmpy (tests/test_layering.py checks it).
"""

from .api import ControllerOutputs, ControllerState, Measurement, Reference
from .baselines import ComputedTorque, Pid, boundary_layer_smc, make_controller, paper_f, pd
from .rbf_smc import AUV_6DOF, PAPER_DIVING, PAPER_STEERING, PRESETS, RbfSmc, preset

__all__ = ["AUV_6DOF", "PAPER_DIVING", "PAPER_STEERING", "PRESETS", "ComputedTorque",
           "ControllerOutputs", "ControllerState", "Measurement", "Pid", "RbfSmc", "Reference",
           "boundary_layer_smc", "make_controller", "paper_f", "pd", "preset"]
