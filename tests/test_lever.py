"""The paper's lever arm on MuJoCo's bending hinges (`sensecpg_mj.lever`,
`SimOptions.ts_lever`): MuJoCo's generalized forces are the reference's F = T / (2 r_seg)
mapped through the chain, at any state."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensecpg_mj import validate
from sensecpg_mj.config import CaterpillarConfig
from sensecpg_mj.engine import Engine
from sensecpg_mj.layout import Layout
from sensecpg_mj.lever import PaperLever
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.task import task_spec


def _forces_both(task: str, n: int, lever: str, seed: int, ref_lever: str = "paper"):
    return validate.body_forces_at_random_state(task, n, lever, seed, ref_lever)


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
    """ts_lever "link" (the ablation, the default until 0.2.6): MuJoCo's hinges give T / L,
    the reference's lever="link" to rounding and not the paper's; so the addition is what
    makes the difference."""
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
    assert CaterpillarConfig().sim.ts_lever == "paper"  # the default since 0.2.7 (docs/DECISIONS.md)
    saved = CaterpillarConfig().to_dict()
    saved["sim"]["ts_lever"] = "link"
    assert CaterpillarConfig.from_dict(saved).sim.ts_lever == "link"  # a saved choice is kept
    del saved["sim"]["ts_lever"]
    assert CaterpillarConfig.from_dict(saved).sim.ts_lever == "link"  # as it ran, before 0.2.5


def test_the_reference_lever_is_checked():
    cfg = CaterpillarConfig()
    with pytest.raises(ValueError, match="lever"):
        PointMassModel(cfg, 1, lever="arm")
    with pytest.raises(ValueError, match="compiled"):
        PointMassModel(cfg, 1, lever="link", compiled=True)
