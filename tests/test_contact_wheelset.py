"""The contact unit over its eight wheels (interface order) and derailment geometry.

References: docs/interface.md ("Frames, signs and units": y positive left, z up, forces by the rail on the wheel; the
left flange is on the inner side, so a wheelset moved left is pushed back, Fy < 0 on the left
wheel); the seed's lateral derailment limit (94 mm): a wheel 100 mm off its rail has left it.
Mirror symmetry (L <-> R, y -> -y) holds by construction (kernels.py computes every wheel as a
left wheel with mirrored kinematics) and is not tested as a property; the mapping itself is
checked against single-wheel calls below.
"""
from __future__ import annotations

import numpy as np
import pytest

from subsystems.contact import kernels as K
from subsystems.contact.model import Evaluator, build_contact_model
from subsystems.contact.parameters import load_contact_parameters
from subsystems.interface import WHEELS, role_variables

W_STATIC = 44010 * 9.81 / 8
INPUTS = [v.name for v in role_variables("contact") if v.causality == "input"]
OUTPUTS = [v.name for v in role_variables("contact") if v.causality == "output"]


@pytest.fixture(scope="module")
def model():
    return build_contact_model(load_contact_parameters(), "LMA", "CHN60")


def step(model, values: dict[str, float]) -> dict[str, float]:
    x = np.array([values.get(n, 0.0) for n in INPUTS])
    out = Evaluator(model).step(x, np.zeros(len(OUTPUTS)))
    return dict(zip(OUTPUTS, out))


def test_layout_matches_interface():
    assert len(INPUTS) == K.N_INPUTS and len(OUTPUTS) == K.N_OUTPUTS


def test_wheel_100_mm_off_and_lifted(model):
    """Wheelset 1 moved 100 mm left and lifted 30 mm: no force, finite outputs, dy = +-0.1 m."""
    res = step(model, {"speed": 20.0, "ws1.y": 0.100, "ws1.z": 0.030, "ws1.vy": 0.5, "ws1.vz": -0.2})
    assert all(np.isfinite(v) for v in res.values())
    for s in "LR":
        for q in ("Fx", "Fy", "Fz", "N", "flange"):
            assert res[f"ws1.{s}.{q}"] == 0.0
        assert res[f"ws1.{s}.dy"] == pytest.approx(0.100, abs=1e-12)
        assert res[f"ws1.{s}.uplift"] > 0.0


@pytest.mark.parametrize("offset", [-0.125, -0.100, 0.125, 0.2])
def test_wheel_off_the_rail_on_the_ground_level_is_finite(model, offset):
    """Beside the rail, 10 mm below its top (also beyond the table's grid): no force, finite
    values. (At +100 mm the flange back still overhangs the rail's field corner, 776.5 ... 789.5
    mm, and a wheel that low would be in contact there.)"""
    ev = Evaluator(model)
    out, _ = ev.wheel(speed=20.0, y=offset, z=-0.01)
    assert np.all(np.isfinite(out)) and np.all(out[:4] == 0.0)


def test_flange_contact_sets_flag_and_pushes_back(model):
    """Wheelset moved 10 mm left, rolled so both wheels carry load: the left flange is in
    contact, Fy < 0 on the left wheel (toward the track centre), the flag is set; the right
    wheel runs on its tread."""
    res = step(model, {"speed": 20.0, "ws1.y": 0.0100, "ws1.z": -2e-4, "ws1.roll": 0.007})
    assert res["ws1.L.flange"] == 1.0 and res["ws1.R.flange"] == 0.0
    assert res["ws1.L.Fy"] < -0.3 * res["ws1.L.Fz"] < 0.0  # a 60-70 deg normal: large lateral force
    assert res["ws1.R.N"] > 0.0
    # mirrored: wheelset moved right pushes the right flange, Fy > 0 on the right wheel
    mir = step(model, {"speed": 20.0, "ws1.y": -0.0100, "ws1.z": -2e-4, "ws1.roll": -0.007})
    assert mir["ws1.R.flange"] == 1.0 and mir["ws1.R.Fy"] > 0.0


def test_lateral_force_restores_over_a_sweep(model):
    """Loaded wheelset shifted left: the net lateral force of the two normal forces points
    right (gravitational stiffness, then flange), and vice versa; creep excluded (speed 0)."""
    for y in (0.002, 0.006, 0.0095, 0.011):
        res = step(model, {"ws1.y": y, "ws1.z": -8e-5 - 0.04 * y})
        assert res["ws1.L.Fy"] + res["ws1.R.Fy"] < 0.0, y


def test_contact_step_equals_single_wheel_calls(model):
    rng = np.random.default_rng(7)
    x = np.zeros(K.N_INPUTS)
    x[0] = 25.0
    x[1:33] = rng.normal(0, 1e-3, 32)
    x[2:33:8] = -1e-4  # ws{j}.z loaded
    x[33:] = rng.normal(0, 1e-4, 32)
    out = Evaluator(model).step(x, np.zeros(K.N_OUTPUTS))
    ev = Evaluator(model)
    for w, (j, s) in enumerate(WHEELS):
        m = -1.0 if s == "R" else 1.0
        k, r = 1 + 8 * (j - 1), 33 + 4 * w
        sgn = np.array([m, 1, m, m, m, 1, m, m])
        one, _ = ev.wheel(x[0], *(sgn * x[k:k + 8]), m * x[r], x[r + 1], m * x[r + 2], x[r + 3])
        np.testing.assert_array_equal(out[3 * w:3 * w + 3], [one[0], m * one[1], one[2]])
        np.testing.assert_array_equal(out[24 + 4 * w:28 + 4 * w], [one[3], one[4], m * one[5], one[6]])
