"""The SenseCPG, LocalSenseCPG and Kuramoto controllers (sensecpg_mj.controllers)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sensecpg_mj import controllers as C
from sensecpg_mj.cpg import Observation
from sensecpg_mj.engine import Engine
from sensecpg_mj.suite import task_spec


def fake_obs(spec, p, rng, copies=None):
    n = spec.config.body.n_segments
    return Observation(
        mechanosensors=rng.normal(size=(p, spec.n_mechanosensors)),
        phases=rng.uniform(0, 10, size=(p, spec.config.body.n_oscillators)),
        positions=np.zeros((p, n, 2)),
        gripping=np.zeros((p, n), bool),
        touching=np.zeros((p, n), bool),
        hampered=np.zeros(p, bool),
        copies=np.arange(p) if copies is None else copies,
        bending_angles=np.zeros((p, n - 2)),
    )


def test_parameter_counts():
    crawl, step = task_spec("crawl"), task_spec("climb_step")
    assert C.SenseCPG(crawl).num_params == 2 * 8 * 13 + 16
    assert C.SenseCPG(step).num_params == 2 * 8 * 14 + 16  # the hamper flag is one more sensor
    assert C.Kuramoto(crawl).num_params == 2 * 8 * 7
    assert C.SenseCPG(task_spec("crawl_40")).num_params == 2 * 78 * 118 + 2 * 78  # the paper's 9204 weights each
    # local: RTTS rows see 1 torque + 3 x 2 tensions (7), gripper rows 2 or 3
    assert C.LocalSenseCPG(crawl).num_params == 2 * (3 * 7 + 2 * 2 + 3 * 3) + 16


def test_local_mask_follows_the_paper():
    spec = task_spec("crawl")
    mask = C.local_mask(spec)
    names = np.array(spec.sensor_names)
    assert list(names[mask[0]]) == ["T_s1", "F_gx0", "F_gx1", "F_gx2", "F_gz0", "F_gz1", "F_gz2"]  # RTTS of segment 1
    assert list(names[mask[2]]) == ["T_s3", "F_gx2", "F_gx3", "F_gx4", "F_gz2", "F_gz3", "F_gz4"]
    assert list(names[mask[3]]) == ["F_gx0", "F_gz0"]  # the tail's gripper: no RTTS on the tail
    assert list(names[mask[3 + 2]]) == ["T_s2", "F_gx2", "F_gz2"]
    assert C.local_mask(task_spec("climb_step"))[:, -1].all()  # the hamper flag reaches every oscillator


@settings(max_examples=20, deadline=None)
@given(st.sampled_from(["sense", "local", "kuramoto"]), st.sampled_from(["crawl", "climb_step"]), st.integers(0, 10**6))
def test_flatten_round_trip(name, task, seed):
    ctrl = C.make_controller(name, task_spec(task))
    theta = np.random.default_rng(seed).normal(size=ctrl.num_params)
    np.testing.assert_array_equal(ctrl.flatten(ctrl.unflatten(theta)), theta)


def test_sensecpg_is_eqs_2_and_3():
    spec = task_spec("climb_step")
    ctrl = C.SenseCPG(spec)
    rng = np.random.default_rng(0)
    params = rng.normal(size=(4, ctrl.num_params))
    obs = fake_obs(spec, 2, rng, copies=np.array([1, 3]))  # a group holding copies 1 and 3
    act = ctrl.policy(params)(obs)
    for row, copy in enumerate([1, 3]):
        parts = ctrl.unflatten(params[copy])
        f = obs.mechanosensors[row]
        np.testing.assert_allclose(
            act[row], np.r_[parts["W_cos"] @ f + parts["b_cos"], parts["W_sin"] @ f + parts["b_sin"]], rtol=1e-12
        )


def test_local_sensecpg_ignores_masked_sensors():
    spec = task_spec("crawl")
    ctrl = C.LocalSenseCPG(spec)
    rng = np.random.default_rng(1)
    pol = ctrl.policy(rng.normal(size=(1, ctrl.num_params)))
    obs = fake_obs(spec, 1, rng)
    base = pol(obs)
    mask = C.local_mask(spec)
    obs.mechanosensors[0, ~mask[0]] += 100.0  # what segment 1's RTTS oscillator must not see
    changed = pol(obs)
    assert changed[0, 0] == base[0, 0] and changed[0, 8] == base[0, 8]  # its f_cos and f_sin
    # every oscillator: Eqs. (2)-(3) with the weights of the sensors it does not see at zero,
    # and each sees some (a mask that blocked everything would give only the biases)
    params = rng.normal(size=ctrl.num_params)
    parts = ctrl.unflatten(params)
    f = obs.mechanosensors[0]
    act = ctrl.policy(params[None])(obs)[0]
    np.testing.assert_allclose(
        act,
        np.r_[(parts["W_cos"] * mask) @ f + parts["b_cos"], (parts["W_sin"] * mask) @ f + parts["b_sin"]],
        rtol=1e-12,
    )
    assert mask.any(axis=1).all() and not mask.all()
    assert np.abs(act - np.r_[parts["b_cos"], parts["b_sin"]]).min() > 0


def test_kuramoto_is_eq_13():
    spec = task_spec("crawl")
    ctrl = C.Kuramoto(spec)
    rng = np.random.default_rng(2)
    theta = rng.normal(size=ctrl.num_params)
    obs = fake_obs(spec, 1, rng)
    a = ctrl.policy(theta)(obs)[0]
    phi = obs.phases[0]
    parts = ctrl.unflatten(theta)
    kappa, rho = parts["kappa"], parts["rho"]
    assert np.all(np.diag(kappa) == 0)
    coupling = a[:8] * np.cos(phi) + a[8:] * np.sin(phi)
    expect = (kappa * np.sin(phi[:, None] - phi[None, :] - rho)).sum(axis=1)
    np.testing.assert_allclose(coupling, expect, atol=1e-12)


def test_a_population_runs_each_copy_with_its_own_parameters():
    spec = task_spec("crawl", time_limit=1.0)
    ctrl = C.SenseCPG(spec)
    params = np.random.default_rng(3).normal(size=(3, ctrl.num_params))
    together = Engine(spec, 3, threads=2).run(ctrl.policy(params)).returns
    alone = [Engine(spec, 1, threads=1).run(ctrl.policy(params[i])).returns[0] for i in range(3)]
    np.testing.assert_allclose(together, alone, rtol=0, atol=1e-12)


def test_bad_parameters():
    ctrl = C.SenseCPG(task_spec("crawl"))
    with pytest.raises(ValueError, match="has 224 parameters"):
        ctrl.policy(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="finite"):
        ctrl.policy(np.full(224, np.nan))
    with pytest.raises(ValueError, match="unknown controller 'cpg'"):
        C.make_controller("cpg", task_spec("crawl"))
