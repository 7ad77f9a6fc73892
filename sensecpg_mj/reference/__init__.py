"""The paper's point-mass simulator in NumPy, written independently of the MuJoCo model.

It validates the MuJoCo caterpillar: see `sensecpg_mj.reference.pointmass`.
"""

from sensecpg_mj.reference.pointmass import (DEFAULT_DT_SUB, STATIC_SPEED, PointMassModel,
                                             SimulationDiverged)

__all__ = ["PointMassModel", "SimulationDiverged", "DEFAULT_DT_SUB", "STATIC_SPEED"]
