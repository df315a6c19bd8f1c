"""simulate(), Trajectory.metrics(), metrics functions and parameter sets."""

import dataclasses
import json

import numpy as np
import pytest

import vppwalker
from vppwalker import metrics, params


def test_ip_r2_of_concurrent_lines():
    # Forces from CoPs on the ground all aimed at (0.05, 0.3) m relative to the CoM.
    cop_x = np.linspace(-0.15, 0.15, 7)
    cop_z = np.full(7, -0.95)
    fx, fz = 0.05 - cop_x, 0.3 - cop_z
    for method in ("vielemeyer", "lsq"):
        ipx, ipz, r2 = metrics.ip_r2(cop_x, cop_z, fx * 700, fz * 700, method=method)
        assert abs(ipx - 0.05) < 1e-9 and abs(ipz - 0.3) < 1e-9 and abs(r2 - 1) < 1e-12


def test_collision_fraction_of_a_vault_and_a_bounce():
    a = np.linspace(-0.3, 0.3, 9)
    # Vault: force along the leg, velocity perpendicular: CF = 0.
    assert metrics.collision_fraction(np.sin(a), np.cos(a), np.cos(a), -np.sin(a)) < 1e-12
    # Bounce: force opposite to the velocity: CF = 1.
    cf = metrics.collision_fraction(np.zeros(9), np.ones(9), np.zeros(9), -np.ones(9))
    assert abs(cf - 1) < 1e-12


def test_simulate_returns_numpy_trajectory_and_metrics():
    # Long enough for the engine's analysis: from 5 s on, at least 6 heel strikes.
    t = vppwalker.simulate(seconds=12.0)
    n = len(t.time)
    assert n == pytest.approx(12000, abs=2)
    assert t.q.shape == (n, 11) and t.grf.shape == (n, 4) and t.activation.shape == (n, 14)
    assert t.summary["fell"] is False
    m = t.metrics()
    assert 0.9 < m["speed_mps"] < 1.8
    assert 0.0 < m["collision_fraction"] < 1.0
    assert np.isfinite(m["r2"]) and m["r2"] <= 1.0
    assert m["window_start_s"] == 5.0 and m["heel_strikes"] >= 6
    assert t.metrics("lsq")["r2"] != m["r2"]
    assert "r2_error" in vppwalker.simulate(seconds=1.0).metrics(), "too short to analyse"
    with pytest.raises(vppwalker.MetricsError):
        t.metrics("nope")
    assert len(t.events) > 4


def test_trajectory_is_a_dataclass_with_a_typed_field_per_recorded_signal():
    signals, events, summary = vppwalker._core.simulate(None, 0.3)
    t = vppwalker.simulate(seconds=0.3)
    assert dataclasses.is_dataclass(t)
    names = {f.name for f in dataclasses.fields(t)}
    # Every signal the engine records is a field (and nothing else is an array field).
    assert set(signals) == set(t.arrays) == names - {"summary", "events", "body_weight"}
    for k, v in signals.items():
        np.testing.assert_array_equal(getattr(t, k), v)
        assert getattr(t, k).dtype == v.dtype
    assert t.contact.dtype == np.bool_ and t.q.dtype == np.float64
    wall = {"wall_seconds", "realtime_factor"}  # the only parts of a run that vary
    assert t.events == events
    assert {k: v for k, v in t.summary.items() if k not in wall} == {
        k: v for k, v in json.loads(summary).items() if k not in wall}
    assert t.body_weight == vppwalker._core.body_weight()
    with pytest.raises(AttributeError):
        t.no_such_signal  # noqa: B018
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.q = t.qd


def test_simulate_rejects_bad_terrain_and_seconds():
    with pytest.raises(vppwalker.ConfigError):
        vppwalker.simulate(seconds=-1)
    with pytest.raises(vppwalker.ConfigError, match="terrain"):
        vppwalker.simulate(seconds=0.1, terrain="ice")


def test_params_round_trip_as_dict_and_json(tmp_path):
    d = params.default()
    assert d["reflex"]["g_sol"] == 1.2
    d["reflex"]["g_sol"] = 1.3
    p = tmp_path / "p.json"
    params.save(d, p)
    back = params.load(p)
    assert back == params.load(json.dumps(d)) == d
    assert params.load({"reflex": {"k_p": 2.0}})["reflex"]["k_p"] == 2.0
    env = vppwalker.VppWalkerEnv(params={"reflex": {"k_p": 2.0}})
    assert json.loads(env._core.spec_json())["model"]["reflex"]["k_p"] == 2.0
    assert len(params.reflex_names()) == 27
    lo, hi = params.reflex_bounds()["g_sol"]
    assert lo <= 1.2 <= hi


def test_reflex_action_zero_is_the_model_and_one_changes_it():
    env = vppwalker.VppWalkerEnv(action_mode="reflex", reset_noise={"speed": 0.0, "joint_angle": 0.0})
    res = vppwalker.VppWalkerEnv(reset_noise={"speed": 0.0, "joint_angle": 0.0})
    env.reset(seed=0)
    res.reset(seed=0)
    for _ in range(20):
        a, *_ = env.step(np.zeros(12, np.float32))
        b, *_ = res.step(np.zeros(14, np.float32))
    assert np.array_equal(a, b)
    c, *_ = env.step(np.ones(12, np.float32))
    d, *_ = res.step(np.zeros(14, np.float32))
    assert not np.array_equal(c, d)
