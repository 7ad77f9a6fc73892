"""The paper's point-mass simulator in NumPy, written independently of the MuJoCo model.

It validates the MuJoCo caterpillar: see `sensecpg_mj.reference.pointmass`. The
names below are loaded lazily, so `python -m sensecpg_mj.reference.pointmass`
runs the module without importing it twice.
"""

__all__ = ["PointMassModel", "SimulationDiverged", "DEFAULT_DT_SUB", "IMPLICIT_DT_SUB", "INTEGRATORS", "STATIC_SPEED"]


def __getattr__(name):
    if name in __all__:
        from sensecpg_mj.reference import pointmass

        return getattr(pointmass, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
