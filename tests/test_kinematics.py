"""Analytic kinematics (paper eqs 1-6) against MuJoCo's own kinematics of the same MJCF."""

import math

import mujoco
import numpy as np
import pytest

from rnmujoco.errors import StrokeError, WorkspaceError
from rnmujoco.physics.kinematics import kinematics
from rnmujoco.physics.model import ARM_XML, arm_geometry


@pytest.fixture(scope="module")
def arm():
    m = mujoco.MjModel.from_xml_path(str(ARM_XML))
    return m, mujoco.MjData(m)


def test_forward_kinematics_equals_mujoco_site(arm):
    m, d = arm
    kin = kinematics()
    geo = kin.geo
    rng = np.random.default_rng(1)
    for _ in range(300):
        l_ac = geo.ac_min_m + rng.uniform(0, geo.ac_stroke_m)
        l_de = geo.de_min_m + rng.uniform(0, geo.de_stroke_m)
        t1, t2 = kin.angles_from_lengths(l_ac, l_de)
        d.qpos[:] = (t1, t2, 0.0)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        x, z = kin.forward(l_ac, l_de)
        o1 = d.site("O1").xpos
        assert abs(o1[0] - x) < 1e-6 and abs(o1[2] - z) < 1e-6 and abs(o1[1]) < 1e-12
        # the tendon (the cylinder's line of force) has the same length MuJoCo computes
        assert d.ten_length[m.tendon("AC").id] == pytest.approx(l_ac, abs=1e-9)
        assert d.ten_length[m.tendon("DE").id] == pytest.approx(l_de, abs=1e-9)


def test_inverse_of_forward_is_identity():
    kin = kinematics()
    geo = kin.geo
    rng = np.random.default_rng(2)
    for _ in range(500):
        l = (geo.ac_min_m + rng.uniform(0, geo.ac_stroke_m),
             geo.de_min_m + rng.uniform(0, geo.de_stroke_m))
        x, z = kin.forward(*l)
        back = kin.inverse(float(x), float(z))
        assert np.allclose(back, l, atol=1e-9, rtol=0)


def test_paper_form_of_forward_kinematics():
    """x = L1 cos th1 - L2 cos(th1 + th2'), y = L1 sin th1 + L2 sin(th1 + th2'), th2' = pi - 2 th1 - th2."""
    kin = kinematics()
    g = kin.geo
    t1, t2 = 1.0, -1.7
    x, z = kin.point_from_angles(t1, t2)
    tp = math.pi - 2 * t1 - t2
    assert x == pytest.approx(g.big_arm_m * math.cos(t1) - g.small_arm_m * math.cos(t1 + tp))
    assert z == pytest.approx(g.big_arm_m * math.sin(t1) + g.small_arm_m * math.sin(t1 + tp))


def test_geometry_is_read_from_the_mjcf():
    geo = arm_geometry()
    assert geo.big_arm_m == pytest.approx(1.6)
    assert geo.small_arm_m == pytest.approx(1.4)
    assert geo.ac_stroke_m == pytest.approx(0.300)
    assert geo.de_stroke_m == pytest.approx(0.420)


def test_out_of_reach_point_is_a_workspace_error():
    kin = kinematics()
    with pytest.raises(WorkspaceError, match=r"outside the workspace.*3\.000"):
        kin.inverse(3.5, 0.5)
    with pytest.raises(WorkspaceError, match="outside the workspace"):
        kin.inverse(0.05, 0.0)


def test_point_needing_too_long_a_cylinder_is_a_stroke_error():
    kin = kinematics()
    with pytest.raises(StrokeError, match=r"cylinder (AC|DE) length .* outside its stroke"):
        kin.inverse(2.9, 0.3)


def test_home_keyframe_is_the_default_arc_start_with_head_plumb(arm):
    m, d = arm
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    o1, j = d.site("O1").xpos, d.site("J").xpos
    assert o1[0] == pytest.approx(1.5, abs=1e-6) and o1[2] == pytest.approx(0.2, abs=1e-6)
    assert j[0] == pytest.approx(o1[0], abs=1e-6)  # J straight below O1
