"""The paper's lever arm on MuJoCo's bending hinges (`sensecpg_mj.lever`,
`SimOptions.ts_lever`): MuJoCo's generalized forces are the reference's F = T / (2 r_seg)
mapped through the chain, at any state."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensecpg_mj.config import CaterpillarConfig
from sensecpg_mj.engine import Engine
from sensecpg_mj.layout import Layout
from sensecpg_mj.lever import PaperLever
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.task import task_spec


def _forces_both(task: str, n: int, lever: str, seed: int, ref_lever: str = "paper"):
    """MuJoCo's generalized forces (passive, actuators, the lever's addition) and the
    reference's forces through the segments' Jacobians, at one random state, without
    gravity, contact or grips."""
    rng = np.random.default_rng(seed)
    spec = task_spec(task, n_segments=n, sim={"ts_lever": lever}, body={"g": 0.0})
    b, ceiling = spec.config.body, spec.config.terrain.kind == "ceiling"
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, spec.config)
    d.qpos[lay.bend_qpos] = rng.uniform(-1.0, 1.0, b.n_rtts)
    d.qpos[lay.link_qpos] = rng.uniform(-0.025, 0.015, n - 1)  # links 45 to 85 mm
    d.qpos[lay.root_pitch] = rng.uniform(-0.6, 0.6)
    d.qvel[:] = rng.normal(0.0, 0.5, m.nv)
    d.ctrl[lay.rtts_actuator] = rng.uniform(b.theta_min, b.theta_max, b.n_rtts)
    d.ctrl[lay.damper_x] = 0.0
    if lever == "paper":
        d.qfrc_applied[:] = PaperLever(lay).forces(d.qpos[None], d.qvel[None], d.ctrl[None])[0]
    mujoco.mj_forward(m, d)
    q_mj = d.qfrc_passive + d.qfrc_actuator + d.qfrc_applied
    jac, rows = np.zeros((3, m.nv)), []
    for body in lay.segment_body:
        mujoco.mj_jacBody(m, d, jac, None, body)
        rows.append(jac[[0, 2]].copy())
    vel = np.array([j @ d.qvel for j in rows])
    pos = d.xpos[lay.segment_body][:, [0, 2]]
    s = -1.0 if ceiling else 1.0  # the reference's z is measured from the substrate
    ref = PointMassModel(spec.config, 1, lever=ref_lever)
    ref.x, ref.vx = pos[None, :, 0], vel[None, :, 0]
    ref.z = (spec.config.terrain.ceiling_height - pos[:, 1] if ceiling else pos[:, 1])[None]
    ref.vz = s * vel[None, :, 1]
    ref.targets = d.ctrl[lay.rtts_actuator][None].copy()
    ref.gripping[...] = False
    fx, fz = ref._forces(ref._x, ref._z, ref._vx, ref._vz, np.zeros((1, n), bool))[:2]
    q_ref = sum(j.T @ np.array([fx[0, i], s * fz[0, i]]) for i, j in enumerate(rows))
    return q_mj, q_ref


@settings(max_examples=25, deadline=None)
@given(
    task=st.sampled_from(["crawl", "ceiling", "climb_step"]),
    n=st.integers(min_value=3, max_value=9),
    seed=st.integers(min_value=0, max_value=2**31),
)
def test_mujoco_bends_with_the_papers_lever_at_any_state(task, n, seed):
    """Eqs. (9) and (10) with F = T / (2 r_seg): MuJoCo's forces equal the reference's to
    rounding, on every terrain, odd and even bodies, bent, stretched, shortened and moving."""
    q_mj, q_ref = _forces_both(task, n, "paper", seed)
    assert np.allclose(q_mj, q_ref, rtol=0.0, atol=1e-12 * max(1.0, np.abs(q_ref).max()))


def test_the_hinges_alone_act_through_the_link_length():
    """ts_lever "link" (the default): MuJoCo's hinges give T / L, the reference's lever="link"
    to rounding and not the paper's; so the addition is what makes the difference."""
    for seed in range(5):
        q_link, q_paper = _forces_both("crawl", 5, "link", seed)
        _, q_ref_link = _forces_both("crawl", 5, "link", seed, ref_lever="link")
        assert np.allclose(q_link, q_ref_link, rtol=0.0, atol=1e-12)
        assert np.abs(q_link - q_paper).max() > 1e-3 * np.abs(q_paper).max()


def test_at_rest_length_the_two_levers_agree():
    """With every link at 2 r_seg the hinges' T / L is already T / (2 r_seg): no addition."""
    spec = task_spec("crawl")
    m = mujoco.MjModel.from_xml_string(spec.xml())
    lay = Layout.from_model(m, spec.config)
    qpos = np.zeros((2, m.nq))
    qpos[:, lay.bend_qpos] = [[0.4, -0.2, 0.9], [-1.0, 0.3, 0.1]]
    ctrl = np.zeros((2, m.nu))
    ctrl[:, lay.rtts_actuator] = 0.5
    assert np.abs(PaperLever(lay).forces(qpos, np.zeros((2, m.nv)), ctrl)).max() < 1e-15


def test_the_engine_writes_the_addition_only_under_the_papers_lever():
    forces = {}
    for lever in ("paper", "link"):
        spec = task_spec("crawl", time_limit=0.5, sim={"ts_lever": lever})
        eng = Engine(spec, 2, 1)
        rec = eng.run(np.zeros(spec.action_size), record_inputs=True).inputs
        forces[lever] = rec["qfrc_applied"]
    assert np.abs(forces["link"]).max() == 0.0
    assert np.abs(forces["paper"]).max() > 0.0


def test_ts_lever_is_checked_and_old_configs_keep_the_hinges():
    with pytest.raises(ValueError, match="ts_lever"):
        CaterpillarConfig.from_dict({"sim": {"ts_lever": "arm"}})
    assert CaterpillarConfig().sim.ts_lever == "link"  # not yet the default (docs/DECISIONS.md)
    saved = CaterpillarConfig().to_dict()
    saved["sim"]["ts_lever"] = "paper"
    assert CaterpillarConfig.from_dict(saved).sim.ts_lever == "paper"  # a saved choice is kept
    del saved["sim"]["ts_lever"]
    assert CaterpillarConfig.from_dict(saved).sim.ts_lever == "link"  # as it ran, before 0.2.5


def test_the_reference_lever_is_checked():
    cfg = CaterpillarConfig()
    with pytest.raises(ValueError, match="lever"):
        PointMassModel(cfg, 1, lever="arm")
    with pytest.raises(ValueError, match="compiled"):
        PointMassModel(cfg, 1, lever="link", compiled=True)
