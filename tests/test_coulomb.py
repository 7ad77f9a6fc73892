"""The substrate's Coulomb friction as a dry-friction tendon (`SimOptions.coulomb =
"tendon"`): the contacts are frictionless, and each control step a free segment on the
substrate gets the paper's limit eta N, N its contact's normal force (docs/DECISIONS.md,
"The ground row's cause")."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sensecpg_mj import validate
from sensecpg_mj.config import CaterpillarConfig
from sensecpg_mj.cpg import COULOMB_SLIP_SPEED
from sensecpg_mj.layout import Layout
from sensecpg_mj.reference import STATIC_SPEED
from sensecpg_mj.runtime import IO, Runtime
from sensecpg_mj.task import task_spec

REPO = __import__("pathlib").Path(__file__).resolve().parent.parent


def _body(task: str, coulomb: str, seconds: float = 1.0, body: dict | None = None):
    spec = task_spec(task, time_limit=seconds, sim={"coulomb": coulomb}, body=body)
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, spec.config)
    io, runtime = IO.from_data(d), Runtime(spec, lay, 1)
    mujoco.mj_forward(m, d)
    runtime.reset(io)
    mujoco.mj_forward(m, d)
    return spec, m, d, lay, io, runtime


def _control_steps(spec, m, d, io, runtime, k: int) -> None:
    zero = np.zeros((1, spec.action_size))
    for _ in range(k):
        runtime.act(io, zero)
        mujoco.mj_step(m, d, spec.config.n_substeps)
        mujoco.mj_forward(m, d)
        runtime.settle(io)


def test_the_option_is_checked_and_old_configs_keep_the_contacts_friction():
    with pytest.raises(ValueError, match="coulomb"):
        CaterpillarConfig.from_dict({"sim": {"coulomb": "damper"}})
    saved = CaterpillarConfig().to_dict()
    saved["sim"]["coulomb"] = "tendon"
    assert CaterpillarConfig.from_dict(saved).sim.coulomb == "tendon"  # a saved choice is kept
    del saved["sim"]["coulomb"]
    assert CaterpillarConfig.from_dict(saved).sim.coulomb == "contact"  # saved before 0.2.6
    assert COULOMB_SLIP_SPEED == STATIC_SPEED  # the reference's static friction, the same speed


@pytest.mark.parametrize("task", ["crawl", "climb_step", "ceiling"])
def test_under_the_tendon_every_substrate_contact_is_frictionless(task):
    spec = task_spec(task, sim={"coulomb": "tendon"})
    m = mujoco.MjModel.from_xml_string(spec.xml())
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert colliding and all(m.geom_condim[g] == 1 for g in colliding)
    assert task_spec(task).config.sim.coulomb == "tendon"  # the default since 0.2.7
    contact = mujoco.MjModel.from_xml_string(task_spec(task, sim={"coulomb": "contact"}).xml())
    segment = contact.geom(f"seg{spec.config.body.middle}_contact").id
    assert contact.geom_condim[segment] == 3  # "contact", the ablation: MuJoCo's friction


FLAT = {**validate.NO_GRIP, "k_rtts": 0.0}
"""A straight body that lies still: no grips, no RTTS."""


def _push(spec, m, d, lay, io, runtime, force: float, steps: int) -> None:
    """`steps` control steps with `force` N along +x on every segment."""
    d.xfrc_applied[lay.segment_body, 0] = force
    _control_steps(spec, m, d, io, runtime, steps)


def test_a_resting_body_reads_its_weight_and_its_friction_limit():
    """The flat body on the ground: each segment's contact force is its weight, and its dry
    friction's limit is eta_static times that (the segments are at rest)."""
    spec, m, d, lay, io, runtime = _body("crawl", "tendon", body=FLAT)
    _control_steps(spec, m, d, io, runtime, 50)
    b = spec.config.body
    normal = np.abs(d.sensordata[lay.normal_sensor + 2])
    assert runtime.cpg.touching.all()
    assert np.allclose(normal, b.m_seg * b.g, rtol=1e-3)
    assert np.all(np.abs(d.actuator_velocity[lay.damper_x]) < COULOMB_SLIP_SPEED)
    runtime.act(io, np.zeros((1, spec.action_size)))  # the limits of the next control step
    assert np.allclose(m.tendon_frictionloss[lay.friction_tendon], b.eta_static * normal, rtol=1e-12)


@pytest.mark.parametrize(
    "fraction, expect_slide, eta",
    [
        (0.5, False, None),
        (2.0, True, None),
        # the paper's two coefficients apart (Table 1 has them equal): a push between
        # eta_dynamic and eta_static m g is held at rest, one above eta_static slides
        (0.75, False, {"eta_static": 0.2, "eta_dynamic": 0.1}),
        (1.5, True, {"eta_static": 0.2, "eta_dynamic": 0.1}),
    ],
)
def test_a_push_below_the_limit_holds_and_above_it_slides_at_the_analytic_speed(fraction, expect_slide, eta):
    """Every segment of the flat body pushed along x by `fraction` of eta_static m g: below 1,
    static friction holds it; above, it slides at the terminal speed of the paper's law,
    m dv/dt = F - eta_dynamic m g - eta_viscosity v, so v = (F - eta_dynamic m g) / eta_viscosity."""
    spec, m, d, lay, io, runtime = _body("crawl", "tendon", seconds=2.0, body={**FLAT, **(eta or {})})
    b = spec.config.body
    _control_steps(spec, m, d, io, runtime, 20)
    x0 = d.qpos[lay.root_x]
    weight = b.m_seg * b.g
    _push(spec, m, d, lay, io, runtime, fraction * b.eta_static * weight, 50)
    v = d.actuator_velocity[lay.damper_x]
    if expect_slide:
        terminal = (fraction * b.eta_static * weight - b.eta_dynamic * weight) / b.eta_viscosity
        assert np.allclose(v, terminal, rtol=0.02), (v, terminal)
    else:
        # MuJoCo's dry friction is a soft constraint and creeps: slower than the speed the
        # reference itself takes for rest, over the whole push
        seconds = 50 * spec.config.sim.control_dt
        assert abs(d.qpos[lay.root_x] - x0) < COULOMB_SLIP_SPEED * seconds and np.all(np.abs(v) < COULOMB_SLIP_SPEED)


def test_the_contact_adds_no_force_along_the_substrate():
    """A sliding body: every contact force is along the normal alone (frictionless)."""
    spec, m, d, lay, io, runtime = _body("crawl", "tendon", body=FLAT)
    _control_steps(spec, m, d, io, runtime, 20)
    d.qvel[lay.root_x] = 0.05
    _control_steps(spec, m, d, io, runtime, 1)
    assert d.ncon == spec.config.body.n_segments
    force = np.zeros(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        assert force[0] > 0.0 and force[1] == 0.0 and force[2] == 0.0


@pytest.mark.slow
def test_the_ground_row_keeps_to_the_reference_under_the_papers_lever_and_the_tendon():
    """The closed-loop gate's ground row, which parts under the paper's lever with MuJoCo's
    contact friction (the tail hops off the substrate as it slides), passes with the
    friction on the tendons."""
    folder = REPO / "results-v0.2" / "ground" / "seed0"
    r = validate.closed_loop_compare(folder, sim={"ts_lever": "paper", "coulomb": "tendon"})
    assert r["ok"], r


def test_unequal_coefficients_need_the_tendon():
    """MuJoCo's contact friction has one coefficient; the tendon takes the paper's two."""
    body = {"eta_static": 0.2, "eta_dynamic": 0.1}
    with pytest.raises(ValueError, match="coulomb='tendon'"):
        task_spec("crawl", body=body, sim={"coulomb": "contact"}).xml()
    assert "frictionloss" in task_spec("crawl", body=body).xml()
