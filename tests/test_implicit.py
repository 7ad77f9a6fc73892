"""The point-mass model's implicit sub-step (`integrator="implicit"`): its Jacobian is the
forces' own, the compiled kernel repeats the NumPy definition, it is stable far past the
explicit scheme's limit, and it gives the explicit scheme's gaits at its default sub-step
(the full study: `python -m sensecpg_mj.reference.convergence`)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensecpg_mj import waves
from sensecpg_mj.reference import IMPLICIT_DT_SUB, PointMassModel, compiled
from sensecpg_mj.reference import convergence
from sensecpg_mj.task import task_spec

needs_numba = pytest.mark.skipif(not compiled.available(), reason=compiled.MISSING)


@settings(max_examples=20, deadline=None)
@given(
    damping=st.sampled_from(["axial", "full"]),
    grip_z=st.sampled_from(["frozen", "spring"]),
    seed=st.integers(0, 10_000),
)
def test_the_damping_jacobian_is_the_derivative_of_the_forces(damping, grip_z, seed):
    """dF/dv by central differences of `_forces` on a bent, moving body with grips: equal
    to the analytic Jacobian, on every row a constraint does not replace (a frozen grip's z
    force is whatever cancels the others)."""
    spec = task_spec("crawl")
    m = PointMassModel(spec.config, 1, damping=damping, grip_z=grip_z)
    rng = np.random.default_rng(seed)
    n = m.n
    x = m.x + rng.normal(0, 0.005, (1, n))
    z = m.z + 0.01 + rng.uniform(-0.005, 0.005, (1, n))  # above the floor: no mass is pressed
    vx, vz = rng.normal(0, 0.2, (1, n)), rng.normal(0, 0.2, (1, n))
    m.gripping[...] = rng.random((1, n)) < 0.4
    m.x_grip[...], m.z_grip[...] = x, z
    on = np.zeros((1, n), dtype=bool)  # off the substrate: no friction, whose sign is not smooth
    jac = m._damping_jacobian(x, z, on, vx)[0]
    h = 1e-6
    numeric = np.zeros_like(jac)
    for k in range(2 * n):
        dv = np.zeros(2 * n)
        dv[k] = h
        ux, uz = dv[0::2][None], dv[1::2][None]
        fp = m._forces(x, z, vx + ux, vz + uz, on)
        fm = m._forces(x, z, vx - ux, vz - uz, on)
        numeric[:, k] = np.stack([fp[0] - fm[0], fp[1] - fm[1]], axis=-1).reshape(-1) / (2 * h)
    rows = np.ones(2 * n, dtype=bool)
    if grip_z == "frozen":
        rows[1::2] = ~m.gripping[0]
    np.testing.assert_allclose(jac[rows], numeric[rows], rtol=0, atol=1e-5 * np.abs(numeric).max())


def _pair(task, copies=2, **kw):
    spec = task_spec(task)
    models = [PointMassModel(spec.config, copies, compiled=c, integrator="implicit", **kw) for c in (False, True)]
    lags = np.linspace(0.5, 1.5, copies)
    for m in models:
        m.reset(np.stack([waves.travelling_wave(spec.config.body, lag=lag) for lag in lags]))
    return spec, models


def _assert_close(a, b, atol=1e-9):
    for name in ("x", "z", "vx", "vz"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=atol, err_msg=name)
    np.testing.assert_array_equal(b.gripping, a.gripping)


@needs_numba
@pytest.mark.parametrize("task", ["crawl", "climb_step", "ceiling", "condition_b"])
def test_the_compiled_implicit_sub_steps_repeat_the_numpy_definition(task):
    """Random feedback actions for 30 control steps: the banded compiled solve gives the
    dense NumPy solve's states, to rounding."""
    spec, models = _pair(task)
    for a in np.random.default_rng(1).uniform(-1, 1, (30, 2, spec.action_size)):
        for m in models:
            m.step(a)
    _assert_close(*models)


@needs_numba
def test_the_step_face_stops_a_pushed_body_in_both_kernels():
    """A body placed with its head at the step's face and pushed into it: for the first
    control steps the face holds the head there, in the NumPy and the compiled implicit
    scheme alike and as in the explicit scheme."""
    spec = task_spec("climb_step")
    t = spec.config.terrain
    models = [
        PointMassModel(spec.config, 1, integrator=i, compiled=c)
        for i, c in (("implicit", False), ("implicit", True), ("verlet", True))
    ]
    for m in models:
        m.reset(waves.travelling_wave(spec.config.body, lag=0.5))
        shift = t.step_x - 1e-9 - m.x[0, -1]
        m.x, m.x_grip = m.x + shift, m.x_grip + shift  # the grips move with the body
        m.external_force = np.array([0.05, 0.0])
    for _ in range(3):
        for m in models:
            m.step(np.zeros(spec.action_size))
    _assert_close(*models[:2])
    for m in models:
        assert t.step_x - 1e-6 < m.x[0, -1] < t.step_x  # held at the face
    np.testing.assert_allclose(models[0].x, models[2].x, rtol=0, atol=1e-5)


@needs_numba
def test_the_stiffest_body_is_stable_at_the_papers_10_ms():
    """The ground body (k_RTTS 5) under a travelling wave, one sub-step a control step: the
    explicit scheme blows up beyond 1.43e-4 s; the implicit one stays at the speeds that
    fine steps give (under 30 m/s, `reference.pointmass`'s table)."""
    spec = task_spec("ground")
    m = PointMassModel(spec.config, 1, integrator="implicit", dt_sub=0.01, compiled=True)
    m.reset(waves.travelling_wave(spec.config.body, lag=1.0))
    vmax = 0.0
    for _ in range(500):
        m.step(np.zeros(spec.action_size))
        vmax = max(vmax, float(np.hypot(m.vx, m.vz).max()))
    assert np.isfinite(vmax) and vmax < 30.0


@needs_numba
@pytest.mark.parametrize("task, lag", [("crawl", 0.5), ("ground", 1.0), ("climb_step", 1.0)])
def test_at_its_default_sub_step_the_implicit_scheme_gives_the_explicit_gait(task, lag):
    """10 s open-loop waves: the displacement and the sensors' p95 within the study's 5 %,
    the grip duty within 0.01, of the explicit scheme at its default sub-step."""
    spec = task_spec(task, time_limit=10.0)
    ref = convergence._run(spec, (lag,), False, "verlet", 6.25e-5)
    got = convergence._run(spec, (lag,), False, "implicit", IMPLICIT_DT_SUB)
    assert abs(got["d"] / ref["d"] - 1.0) <= convergence.TOLERANCE
    assert abs(got["duty"] - ref["duty"]) <= convergence.DUTY_TOLERANCE
    for group, value in ref["p95"].items():
        assert abs(got["p95"][group] / value - 1.0) <= convergence.TOLERANCE, group


def test_an_unknown_integrator_is_refused():
    with pytest.raises(ValueError, match="integrator must be one of 'verlet', 'implicit'"):
        PointMassModel(task_spec("crawl").config, 1, integrator="rk4")
