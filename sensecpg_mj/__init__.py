"""sensecpg_mj: SenseCPG-PGPE (Ishige et al., Soft Robotics 2019) on MuJoCo.

Data flows one way: `config` -> `model` (MJCF) -> `suite` (one dm_control
environment) or `engine` (a population on mujoco.batch), both driven by the
batched CPG of `cpg`; `reference` is the paper's point-mass model for validation.
"""

import os as _os
import sys as _sys


def _headless_rendering() -> None:
    """Offscreen rendering on a machine with no display: EGL unless the user chose a backend.

    MuJoCo and dm_control pick their OpenGL backend when they are first imported, GLFW first,
    which fails without a display. Setting MUJOCO_GL covers what is imported after this
    package; where `mujoco.rendering` or `dm_control.suite` were imported before it and took
    GLFW, their choice is switched to EGL too, so the default holds whatever came first."""
    if "MUJOCO_GL" in _os.environ:
        return  # the user's choice
    _os.environ["MUJOCO_GL"] = "egl"
    if _sys.platform != "linux" or _os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY"):
        return
    classic = _sys.modules.get("mujoco.rendering.classic.gl_context")
    if classic is not None and getattr(classic, "_MUJOCO_GL", "egl") != "egl":
        try:
            from mujoco.egl import GLContext
        except (ImportError, OSError):  # no EGL on this machine: leave what was chosen
            return
        classic.GLContext = GLContext
        legacy = _sys.modules.get("mujoco.gl_context")
        if legacy is not None:
            legacy.GLContext = GLContext
    render = _sys.modules.get("dm_control._render")
    if render is not None and render.BACKEND not in ("egl", None) and render.BACKEND != "osmesa":
        try:
            from dm_control._render.pyopengl.egl_renderer import EGLContext
        except (ImportError, OSError, RuntimeError):
            return
        render.Renderer, render.BACKEND, render.USING_GPU = EGLContext, "egl", True


_headless_rendering()

__version__ = "0.2.7"

PHYSICS_VERSION = "0.2.0"
"""The first version whose physics and sensors today's code runs (CHANGELOG.md). A run
recorded by an earlier version was trained on a model since changed (in 0.2.0: the
gripper's z hold, which fought the contact, and the body conditions' k_RTTS units), so
evaluating it today does not give its report: it is superseded
(`sensecpg_mj.training.run.superseded`)."""

TERRAIN_PHYSICS_VERSION = {"step": "0.2.1"}
"""Where a later version changed the physics of one terrain only, the first version that
runs it as today (0.2.1: the step's edge lets a centre within eps_hampered of the top over,
as Eq. (14) does); other terrains keep `PHYSICS_VERSION`."""
