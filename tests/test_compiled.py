"""The compiled point-mass sub-steps (sensecpg_mj.reference.compiled) against the NumPy
model they repeat: the same states on every option and terrain, bit for bit in the explicit
scheme and to rounding in the implicit one."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sensecpg_mj import waves
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.reference import compiled
from sensecpg_mj.task import task_spec

pytestmark = pytest.mark.skipif(not compiled.available(), reason=compiled.MISSING)

STATE = ("x", "z", "vx", "vz")


def _pair(task, copies=2, **kw):
    spec = task_spec(task)
    models = [PointMassModel(spec.config, copies, compiled=c, **kw) for c in (False, True)]
    phases = waves.travelling_wave(spec.config.body)
    for m in models:
        m.reset(np.broadcast_to(phases, (copies, len(phases))))
    return spec, models


def _step_both(models, actions):
    for a in actions:
        for m in models:
            m.step(a)


def _assert_same(numpy_model, compiled_model, atol=0.0):
    """Equal to the last bit (atol 0), or within atol (the implicit scheme's banded solve)."""
    for name in STATE:
        got, want = getattr(compiled_model, name), getattr(numpy_model, name)
        np.testing.assert_allclose(got, want, rtol=0, atol=atol, err_msg=name)
    np.testing.assert_array_equal(compiled_model.gripping, numpy_model.gripping)
    a, b = numpy_model.observe(), compiled_model.observe()
    np.testing.assert_allclose(b["mechanosensors"], a["mechanosensors"], rtol=0, atol=atol)


@pytest.mark.parametrize("task", ["crawl", "climb_step", "ceiling", "condition_b"])
def test_the_compiled_sub_steps_give_the_numpy_models_states_bit_for_bit(task):
    """Random feedback actions for 30 control steps (the grips come and go, the step blocks
    the head, the ceiling's gravity points away): every state and sensor is identical."""
    spec, models = _pair(task)
    actions = np.random.default_rng(1).uniform(-1, 1, (30, 2, spec.action_size))
    _step_both(models, actions)
    _assert_same(*models)


@pytest.mark.slow
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=st.sampled_from(["crawl", "climb_step", "ceiling", "ground"]),
    damping=st.sampled_from(["axial", "full"]),
    viscous=st.booleans(),
    grip_z=st.sampled_from(["frozen", "spring"]),
    contact=st.booleans(),
    gravity=st.floats(0.0, 2.0),
    push=st.floats(-0.2, 0.2),
    seed=st.integers(0, 1000),
    integrator=st.sampled_from(["verlet", "implicit"]),
)
def test_every_option_of_the_model_is_compiled_alike(
    task, damping, viscous, grip_z, contact, gravity, push, seed, integrator
):
    """The validation hooks and variants (the full damper, no viscous term, the springy z
    hold, no substrate, scaled gravity, an external force) run the same in both, in either
    scheme: bit for bit in the explicit one, to rounding in the implicit one."""
    spec, models = _pair(task, damping=damping, viscous=viscous, grip_z=grip_z, integrator=integrator)
    rng = np.random.default_rng(seed)
    force = rng.uniform(-1, 1, (2, spec.config.body.n_segments, 2)) * push
    for m in models:
        m.contact, m.gravity_scale, m.external_force = contact, gravity, force
    _step_both(models, rng.uniform(-1, 1, (15, 2, spec.action_size)))
    _assert_same(*models, atol=0.0 if integrator == "verlet" else 1e-9)


def test_compiled_refuses_a_non_boolean():
    with pytest.raises(ValueError, match="compiled"):
        PointMassModel(task_spec("crawl").config, 1, compiled="yes")
