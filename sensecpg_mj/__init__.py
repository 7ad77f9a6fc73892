"""sensecpg_mj: SenseCPG-PGPE (Ishige et al., Soft Robotics 2019) on MuJoCo.

Data flows one way: `config` -> `model` (MJCF) -> `suite` (one dm_control
environment) or `engine` (a population on mujoco.batch), both driven by the
batched CPG of `cpg`; `reference` is the paper's point-mass model for validation.
"""

import os as _os

# Offscreen rendering on a machine with no display: EGL unless the user chose.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
