"""Trials on a tilted floor (issue 14 item 2): configuration, posing, physics checks.

Physics checks, each with its tolerance:

* standing still 2 s on a 5 deg slope under the reference controller: the contact forces'
  resultant balances gravity (vertical, ``m g``) within 1 %, the soles do not slip (< 1 mm);
* every estimator's recorded point lies on the tilted plane (< 1e-9 m) in a pushed trial;
* an uphill and a downhill push of equal size: the downhill one is no easier (at least as
  many steps, a COM excursion at least as large, never recovered when the uphill one fell).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import estimators
import models
from bench import schema
from bench.cli import main
from bench.config import PushConfig, TrialConfig
from bench.trial import Measurement, run_trial, settle_robot
from estimators.errors import ConfigError, ModelError
from models.slope import slope_normal, slope_rotation, tilt_floor
from models.state import StateExtractor


def test_slope_normal_and_rotation():
    for s, d in ((5.0, 0.0), (10.0, 90.0), (7.5, 222.0)):
        n = slope_normal(s, d)
        R = slope_rotation(s, d)
        np.testing.assert_allclose(R @ [0, 0, 1], n, atol=1e-15)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        # rising toward the azimuth d: a step along d goes up by tan(s)
        u = np.array([math.cos(math.radians(d)), math.sin(math.radians(d)), 0.0])
        rise = -(n[:2] @ u[:2]) / n[2]
        assert rise == pytest.approx(math.tan(math.radians(s)), rel=1e-12)


@pytest.mark.parametrize("slope,direction", [(5.0, 0.0), (10.0, 90.0), (10.0, 200.0)])
def test_tilt_floor_poses_the_keyframes_flat_on_the_plane(slope, direction):
    level = models.load("atlas")
    d0 = level.make_data("stand")
    robot = tilt_floor(models.load("atlas"), slope, direction)
    m = robot.model
    ex = StateExtractor(robot)
    np.testing.assert_allclose(ex.ground_normal, slope_normal(slope, direction), atol=1e-12)
    for key in ("stand", "stand_left"):
        d = robot.make_data(key)
        ex.update(d)
        touching = ex.contacts.touching
        assert touching.sum() == (2 if key == "stand" else 1)
        # every sole corner of a standing foot on the plane (0.1 mm deep), the soles' normal n
        corners = ex.foot_corners()[touching].reshape(-1, 3)
        depth = (corners - ex.ground_point) @ ex.ground_normal
        np.testing.assert_allclose(depth, -1e-4, atol=2e-5)
        assert d.ncon == 4 * touching.sum()  # each corner sphere touches the tilted plane
        pelvis = m.body(robot.info.pelvis_body).id
        assert d.xmat[pelvis].reshape(3, 3)[2, 2] > math.cos(math.radians(0.5))  # upright
    # the COM's horizontal position kept from the level stand
    d = robot.make_data("stand")
    np.testing.assert_allclose(d.subtree_com[1, :2], d0.subtree_com[1, :2], atol=1e-6)
    assert any("floor tilted" in n for n in robot.info.notes)


def test_tilt_floor_rejects_a_second_tilt_and_a_steep_slope():
    robot = tilt_floor(models.load("atlas"), 5.0, 0.0)
    with pytest.raises(ModelError, match="already tilted"):
        tilt_floor(robot, 5.0, 0.0)
    with pytest.raises(ModelError, match=r"outside \[0, 20\] deg"):
        tilt_floor(models.load("atlas"), 25.0, 0.0)


def test_config_fields_recorded_hashed_and_validated():
    flat = TrialConfig()
    sloped = TrialConfig(slope=5.0, slope_direction=90.0)
    assert sloped.to_dict()["slope"] == 5.0 and sloped.to_dict()["slope_direction"] == 90.0
    assert sloped.trial_id != flat.trial_id
    assert TrialConfig(slope=5.0, slope_direction=180.0).trial_id != sloped.trial_id
    assert TrialConfig.from_dict(sloped.to_dict()).trial_id == sloped.trial_id
    # a level floor keeps the id it had before the slope fields (its stored rows resume)
    import hashlib
    import json

    from bench.config import LATER_FIELDS

    d = flat.to_dict()
    for name in LATER_FIELDS:  # every later field at its default (slopes, sensing, push2)
        del d[name]
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    assert flat.trial_id == hashlib.sha1(text.encode()).hexdigest()[:16]
    for kw, msg in (
        ({"slope": -1.0}, r"^slope: must be in \[0, 20\] deg, got -1.0$"),
        ({"slope": 30}, r"^slope: must be in \[0, 20\] deg, got 30$"),
        ({"slope": "x"}, r"^slope: expected a number in \[0, 20\] deg, got 'x'$"),
        ({"slope_direction": 360.0}, r"^slope_direction: must be in \[0, 360\) deg, got 360.0$"),
        ({"slope_direction": math.nan}, r"^slope_direction: must be in \[0, 360\) deg, got nan$"),
    ):
        with pytest.raises(ConfigError, match=msg):
            TrialConfig(**kw)
    names = schema.names()
    assert "slope_deg" in names and "slope_direction_deg" in names


@pytest.mark.parametrize("argv,needle", [
    (["trial", "--slope", "25"], "slope: must be in [0, 20] deg, got 25.0"),
    (["trial", "--slope-direction", "-5"], "slope_direction: must be in [0, 360) deg, got -5.0"),
    (["run", "--slope", "21"], "slope: must be in [0, 20] deg, got 21.0"),
])  # fmt: skip
def test_cli_bad_slope_is_one_line_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def _contact_resultant(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """World resultant of the floor contact forces on the robot [N]."""
    total = np.zeros(3)
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, f6)
        f = c.frame.reshape(3, 3).T @ f6[:3]  # contact frame -> world; on geom2 from geom1
        total += f if m.geom_bodyid[c.geom1] == 0 else -f
    return total


def test_standing_still_on_a_5_deg_slope_balances_gravity():
    """2 s standing on 5 deg rising toward 30 deg: contact resultant = m g up within 1 %."""
    cfg = TrialConfig(slope=5.0, slope_direction=30.0, stepping=False)
    st = settle_robot(cfg)
    m, d, ctrl = st.robot.model, st.data, st.controller
    measure = Measurement(st.robot)
    mass = float(m.body_subtreemass[1])
    weight = mass * float(np.linalg.norm(m.opt.gravity))
    feet = [m.body(st.robot.info.feet[s].body).id for s in ("left", "right")]
    foot0 = d.xpos[feet].copy()
    forces = []
    n = round(2.0 / m.opt.timestep)
    for k in range(n):
        mujoco.mj_step1(m, d)
        cmd = ctrl.tick(d, *measure(d))
        d.ctrl[:] = cmd.ctrl
        mujoco.mj_step2(m, d)
        if k >= n // 2:
            mujoco.mj_forward(m, d)  # the contact forces of this state
            forces.append(_contact_resultant(m, d))
    mean = np.mean(forces, axis=0)
    assert mean[2] == pytest.approx(weight, rel=0.01)
    assert np.hypot(mean[0], mean[1]) < 0.01 * weight  # no net push along the slope
    assert float(np.max(np.linalg.norm(d.xpos[feet] - foot0, axis=1))) < 1e-3  # no slip
    # the friction the soles need, m g sin(5 deg) along the slope, is carried
    n_hat = StateExtractor(st.robot).ground_normal
    tangential = mean - (mean @ n_hat) * n_hat
    assert np.linalg.norm(tangential) == pytest.approx(weight * math.sin(math.radians(5.0)),
                                                       rel=0.02)  # fmt: skip


def test_estimator_points_lie_on_the_tilted_plane_in_a_trial():
    cfg = TrialConfig(slope=10.0, slope_direction=0.0,
                      push=PushConfig(direction=180.0, magnitude=0.5, magnitude_unit="m/s"))
    res = run_trial(cfg, record=True)
    assert res.row["status"] == "recovered", res.row["message"]
    assert res.row["slope_deg"] == 10.0 and res.row["slope_direction_deg"] == 0.0
    s = res.series
    assert s is not None
    n = slope_normal(10.0, 0.0)
    robot = cfg.load_robot()
    p0 = StateExtractor(robot).ground_point
    for name in estimators.available():
        pts = s.points[name]
        ok = np.all(np.isfinite(pts), axis=1)
        assert ok.mean() > 0.99
        assert float(np.max(np.abs((pts[ok] - p0) @ n))) < 1e-9, name


def test_downhill_push_is_no_easier_than_the_same_push_uphill():
    """0.5 m/s on 10 deg: uphill stands, downhill needs a step and goes further.

    Only this small push is asserted. With larger pushes the SFPE-driven controller does worse
    uphill (measured robust thresholds, force pushes, atlas: 0.6 m/s uphill vs 1.2 downhill at
    5 deg, 0.8 vs 1.0 at 10 deg): uphill the SFPE's rimless wheel flags about half of the
    ticks after the push ``no_root_step_now`` (it cannot take the short uphill step) and the
    first step falls short; ICP-driven, the same 0.8 m/s uphill push at 5 deg recovers.
    """
    rows = {}
    for name, slope_dir in (("up", 0.0), ("down", 180.0)):
        cfg = TrialConfig(slope=10.0, slope_direction=slope_dir,
                          push=PushConfig(direction=0.0, magnitude=0.5, magnitude_unit="m/s"))
        rows[name] = run_trial(cfg).row
    up, down = rows["up"], rows["down"]
    assert up["status"] == "recovered", up["message"]
    assert not (up["fell"] and down["recovered"])
    assert down["n_steps"] >= up["n_steps"]
    if down["recovered"]:
        assert down["max_com_excursion_m"] >= up["max_com_excursion_m"]


def test_tables_and_rows_from_before_slopes_read_as_level_floor(tmp_path):
    from bench.report import _floor_text
    from bench.trial import error_row

    row = error_row(TrialConfig(), 0, "x")
    old = {k: v for k, v in row.items() if k not in ("slope_deg", "slope_direction_deg")}
    df = schema.to_frame([old])
    assert df["slope_deg"].tolist() == [0.0] and df["slope_direction_deg"].tolist() == [0.0]
    # a table written before the slope columns existed
    old_table = df.drop(columns=["slope_deg", "slope_direction_deg"])
    old_table.to_csv(tmp_path / "trials.csv", index=False)
    back = schema.read_table(tmp_path)
    assert back["slope_deg"].tolist() == [0.0]
    assert _floor_text(back) == "level"
    sloped = schema.to_frame([error_row(TrialConfig(slope=5.0, slope_direction=90.0), 0, "x")])
    assert _floor_text(sloped).startswith("5 deg rising toward 90 deg")


def test_wrench_cop_on_a_tilted_plane():
    """The plane COP of a wrench built from a known COP p (force F at p, moment along n)."""
    from models.state import _plane_cop

    rng = np.random.default_rng(2)
    for _ in range(50):
        n = slope_normal(rng.uniform(0.0, 20.0), rng.uniform(0.0, 360.0))
        p0 = rng.uniform(-0.5, 0.5, 3)
        xy = rng.uniform(-0.3, 0.3, 2)
        p = np.r_[xy, p0[2] - (n[0] * (xy[0] - p0[0]) + n[1] * (xy[1] - p0[1])) / n[2]]
        force = np.r_[rng.uniform(-100, 100, 2), rng.uniform(500, 1500)]
        o = p + rng.uniform(-0.3, 0.3, 3) + [0.0, 0.0, 0.9]
        torque_o = rng.uniform(-5, 5) * n + np.cross(p - o, force)  # about o
        np.testing.assert_allclose(_plane_cop(o, force, torque_o, p0, n), xy, atol=1e-10)
