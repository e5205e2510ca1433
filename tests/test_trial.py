"""Trial loop and scoring rules: pushes (impulse, dv), scoring on constructed series, a stand-in."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import mujoco
import numpy as np

import estimators
from controllers import Command
from models.state import StateExtractor


class PDHold:
    """Test stand-in controller: joint PD hold to the posture at its reset (reads no state)."""

    def __init__(self, robot: Any, cfg: Any, stiffness: float = 4.0, damping: float = 0.15) -> None:
        m = robot.model
        self.m = m
        jnt = m.actuator_trnid[:, 0]
        self.qa = m.jnt_qposadr[jnt]
        self.va = m.jnt_dofadr[jnt]
        self.lim = np.abs(m.actuator_ctrlrange).max(axis=1)
        self.kp = stiffness * self.lim  # [N m/rad]
        self.kd = damping * self.lim  # [N m s/rad]
        self.steps: list[Any] = []
        self.fallbacks = {"relaxed": 0, "held": 0}
        self.diverged = False
        self.qref = np.zeros(m.nu)

    def reset(self, data: mujoco.MjData, stance: str) -> None:
        self.qref = data.qpos[self.qa].copy()

    def tick(self, d: mujoco.MjData, state: Any, points: Any) -> Command:
        tau = self.kp * (self.qref - d.qpos[self.qa]) - self.kd * d.qvel[self.va]
        return Command(ctrl=np.clip(tau, -self.lim, self.lim), phase="double", qp_status="ok")


def standin(robot: Any, cfg: Any) -> PDHold:
    """Controller factory for ``--controller test_trial:standin``."""
    return PDHold(robot, cfg)


# -- fixtures -------------------------------------------------------------------------------------
import pytest  # noqa: E402

from bench import scoring  # noqa: E402
from bench.config import PushConfig, TrialConfig  # noqa: E402
from bench.push import Push  # noqa: E402
from bench.trial import run_trial  # noqa: E402


def _floating(mini_robot: Any) -> tuple[mujoco.MjModel, mujoco.MjData, float]:
    """The mini humanoid in zero gravity, 1 m above the floor: no external force but the push."""
    m = mini_robot.model
    m.opt.gravity[:] = 0.0
    d = mini_robot.make_data("stand")
    d.qpos[2] += 1.0
    d.qvel[6:] = np.linspace(-0.3, 0.3, m.nv - 6)  # internal motion must not matter
    mujoco.mj_forward(m, d)
    return m, d, float(m.body_subtreemass[1])


def _com_vel(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    return d.subtree_linvel[1].copy()


# -- pushes: conservation of linear momentum ------------------------------------------------------
@pytest.mark.parametrize("direction", [0.0, 90.0, 210.0])
def test_force_push_changes_momentum_by_its_impulse(mini_robot: Any, direction: float) -> None:
    m, d, mass = _floating(mini_robot)
    spec = PushConfig(
        kind="force", direction=direction, magnitude=120.0, duration=0.05, start=0.01, body="torso"
    )
    push = Push(spec, m, "pelvis", mass)
    assert push.impulse == pytest.approx(120.0 * 0.05, rel=1e-12)
    assert push.dv_implied == pytest.approx(6.0 / mass, rel=1e-12)
    v0 = _com_vel(m, d)
    for k in range(100):
        push.before_step(d, k)
        mujoco.mj_step(m, d)
    dv = _com_vel(m, d) - v0
    a = math.radians(direction)
    # internal forces cancel: total momentum changes by the impulse, up to the O(dt) error of
    # the discrete integration (first order in dt, see the next test; measured up to 2e-3
    # relative at dt = 1 ms, 2e-5 at 10 us)
    np.testing.assert_allclose(
        dv * mass, 6.0 * np.array([math.cos(a), math.sin(a), 0.0]), atol=5e-3 * 6.0
    )
    assert not d.xfrc_applied.any()  # cleared after the push


def test_force_push_impulse_error_shrinks_with_the_timestep(mini_robot: Any) -> None:
    errs = []
    for dt in (1e-3, 1e-4):
        m, d, mass = _floating(mini_robot)
        m.opt.timestep = dt
        push = Push(
            PushConfig(kind="force", magnitude=120.0, duration=0.05, start=0.0, body="torso"),
            m,
            "pelvis",
            mass,
        )
        v0 = _com_vel(m, d)
        for k in range(round(0.06 / dt)):
            push.before_step(d, k)
            mujoco.mj_step(m, d)
        errs.append(np.linalg.norm((_com_vel(m, d) - v0) * mass - [6.0, 0.0, 0.0]))
    assert errs[0] < 5e-3 * 6.0
    assert errs[1] < 0.2 * errs[0]  # first order: ~10x smaller for a 10x smaller step


def test_velocity_push_adds_dv_to_the_com_and_keeps_angular_momentum(mini_robot: Any) -> None:
    m, d, mass = _floating(mini_robot)
    spec = PushConfig(kind="velocity", direction=90.0, magnitude=0.7, start=0.0)
    push = Push(spec, m, "pelvis", mass)
    assert push.impulse == pytest.approx(0.7 * mass, rel=1e-12)
    assert push.dv_implied == pytest.approx(0.7, rel=1e-12)
    v0 = _com_vel(m, d)
    h0 = d.subtree_angmom[1].copy()
    push.before_step(d, 0)
    v1 = _com_vel(m, d)
    np.testing.assert_allclose(v1 - v0, [0.0, 0.7, 0.0], atol=1e-12)  # 90 deg = +y (left)
    np.testing.assert_allclose(d.subtree_angmom[1], h0, atol=1e-9)


def test_velocity_push_rejects_another_body(mini_robot: Any) -> None:
    from estimators.errors import ConfigError

    m = mini_robot.model
    with pytest.raises(ConfigError, match="push_body"):
        Push(PushConfig(kind="velocity", magnitude=0.5, body="torso"), m, "pelvis", 50.0)
    with pytest.raises(ConfigError, match=r"unknown body 'nose'.*valid options: pelvis"):
        Push(PushConfig(kind="force", magnitude=5.0, body="nose"), m, "pelvis", 50.0)


# -- scoring rules on constructed series ----------------------------------------------------------
def test_fall_rules() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    z = np.where(t < 0.63, 0.9, 0.3)
    contacts = [""] * len(t)
    assert scoring.first_fall(t, z, contacts, 0.5) == (
        True,
        pytest.approx(0.63),
        "pelvis_height<0.500 m",
    )
    contacts[40] = "l_hand"
    assert scoring.first_fall(t, z, contacts, 0.5) == (True, pytest.approx(0.40), "contact:l_hand")
    fell, tf, rule = scoring.first_fall(t, np.full(len(t), 0.9), [""] * len(t), 0.5)
    assert (fell, rule) == (False, "") and math.isnan(tf)
    assert scoring.fall_rule(float("nan"), 0.5, "") == "pelvis_height<0.500 m"


def test_recovery_time_of_an_exponentially_settling_com() -> None:
    # COM speed 0.5 exp(-(t - 1)/0.2) after a push at t = 1 s, inside the support after 1.3 s:
    # settled once speed < 0.05 m/s: t = 1 + 0.2 ln 10 = 1.4605 s (closed form)
    dt = 0.002
    t = np.arange(0.0, 3.0, dt)
    speed = np.where(t < 1.0, 0.0, 0.5 * np.exp(-(t - 1.0) / 0.2))
    inside = ~((t > 1.05) & (t < 1.3))
    rec = scoring.recovery_time(t, inside, speed, t_push=1.0, t_push_end=1.1)
    assert rec == pytest.approx(0.2 * math.log(10.0), abs=dt)
    # leaving the support again late means not settled from before then
    inside2 = inside & ~((t > 2.0) & (t < 2.1))
    assert scoring.recovery_time(t, inside2, speed, 1.0, 1.1) == pytest.approx(1.1, abs=dt)
    # still moving at the end: NaN
    assert math.isnan(scoring.recovery_time(t, inside, np.full(len(t), 0.2), 1.0, 1.1))


def test_excursion_step_call_and_measured_dv() -> None:
    t = np.arange(201) * 0.01  # 0 .. 2 s
    ang = np.clip(t - 0.5, 0.0, None)
    com_xy = np.stack([0.1 + 0.3 * np.sin(ang), 0.3 * (1 - np.cos(ang))], axis=1)
    # distance from (0.1, 0): chord 2 r sin(a/2), largest at a = 1.5 rad
    assert scoring.max_excursion(t, com_xy, 0.5) == pytest.approx(0.6 * math.sin(0.75), rel=1e-9)
    flags = (t > 0.835) & (t < 0.9)
    assert scoring.first_step_call(t, flags, 0.5) == pytest.approx(0.34)
    flags_before = t < 0.2  # a call before the push does not count
    assert math.isnan(scoring.first_step_call(t, flags_before, 0.5))
    vel = np.zeros((len(t), 3))
    vel[t >= 0.5] = [0.3, 0.4, 0.0]
    assert scoring.measured_dv(t, vel, np.array([0.6, 0.8, 0.0]), 0.5, 0.6) == pytest.approx(0.5)


def test_prediction_reference() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    pts = {
        "icp": np.tile([0.2, 0.1, 0.0], (len(t), 1)),
        "sfpe": np.tile([0.3, 0.0, 0.0], (len(t), 1)),
    }
    step = SimpleNamespace(
        landed=np.array([0.35, 0.05, 0.0]),
        predictions_at_trigger={
            "icp": np.array([0.25, 0.05, 0.0]),
            "sfpe": np.array([0.4, 0.05, 0.0]),
        },
    )
    kind, ref, pred = scoring.prediction_reference(t, pts, [step], None, 0.3)
    assert kind == "step"
    np.testing.assert_allclose(ref, [0.35, 0.05])
    np.testing.assert_allclose(pred["sfpe"], [0.4, 0.05])
    kind, ref, pred = scoring.prediction_reference(t, pts, [], np.array([0.22, 0.1]), 0.3)
    assert kind == "rest"
    np.testing.assert_allclose(pred["icp"], [0.2, 0.1])
    kind, ref, _ = scoring.prediction_reference(t, pts, [], None, 0.3)
    assert kind == "none" and np.isnan(ref).all()


# -- whole trials with the stand-in controller ----------------------------------------------------
def _cfg(mini_path: str, **kw: Any) -> TrialConfig:
    push = kw.pop("push", PushConfig(kind="force", magnitude=60.0, duration=0.05, start=0.1))
    base: dict[str, Any] = {
        "model": mini_path,
        "push": push,
        "duration": 0.4,
        "controller_name": "test_trial:standin",
    }
    base.update(kw)
    return TrialConfig(**base)


def _same_rows(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    diff = []
    for k in a:
        if k == "wall_time_s":
            continue
        va, vb = a[k], b[k]
        if isinstance(va, float) and isinstance(vb, float) and math.isnan(va) and math.isnan(vb):
            continue
        if va != vb:
            diff.append(k)
    return diff


def test_trial_is_deterministic_and_the_seed_is_the_only_randomness(mini_path: str) -> None:
    r1 = run_trial(_cfg(mini_path, seed=3)).row
    r2 = run_trial(_cfg(mini_path, seed=3)).row
    assert r1["status"] != "error", r1["message"]
    assert _same_rows(r1, r2) == []
    r3 = run_trial(_cfg(mini_path, seed=4)).row
    assert "max_com_excursion_m" in _same_rows(r1, r3)
    z1 = run_trial(_cfg(mini_path, seed=3, perturbation=0.0)).row
    z2 = run_trial(_cfg(mini_path, seed=4, perturbation=0.0)).row
    assert set(_same_rows(z1, z2)) <= {"trial_id", "seed"}


def test_trial_row_records_the_push(mini_path: str) -> None:
    res = run_trial(_cfg(mini_path, control_rate=250.0), record=True)
    row, s = res.row, res.series
    assert row["impulse_ns"] == pytest.approx(60.0 * 0.05, rel=1e-9)
    assert row["push_dv_mps"] == pytest.approx(3.0 / row["mass_kg"], rel=1e-9)
    assert row["mass_kg"] == pytest.approx(50.4, rel=1e-9)
    assert s is not None
    assert len(s.t) == 100  # 0.4 s at 250 Hz: one tick every 4 physics steps
    np.testing.assert_allclose(np.diff(s.t), 0.004, atol=1e-9)
    # the measured dv is the series' COM velocity jump across the push along +x
    i0 = int(np.nonzero(s.t < 0.1 - 1e-9)[0][-1])
    i1 = int(np.searchsorted(s.t, 0.15 + 0.02 - 1e-9))
    assert row["com_dv_measured_mps"] == pytest.approx(s.com_vel[i1, 0] - s.com_vel[i0, 0])
    assert set(s.points) == set(estimators.available())
    frame = s.frame()
    for col in (
        "com_x",
        "dcm_x",
        "cop_x",
        "support_polygon",
        "lin_mom_x",
        "ang_mom_z",
        "sfpe_x",
        "gfpe_step",
        "left_foot_x",
        "right_toe_x",
    ):
        assert col in frame.columns


def test_trial_fall_and_error_are_recorded(mini_path: str) -> None:
    def limp(robot: Any, cfg: Any) -> PDHold:  # no joint torque at all: the robot collapses
        return PDHold(robot, cfg, stiffness=0.0, damping=0.0)

    strong = PushConfig(kind="force", magnitude=300.0, duration=0.1, start=0.1)  # 0.6 m/s
    # no settling: a limp robot falls from its keyframe (with settling it is not_settled, see
    # test_outcomes.py)
    cfg = _cfg(mini_path, duration=1.5, push=strong, settle_max=0.0)
    fell = run_trial(cfg, controller_factory=limp).row
    assert fell["status"] == "fell" and fell["fell"] is True
    assert fell["fall_rule"].startswith(("pelvis_height<", "contact:"))
    assert 0.1 < fell["fall_time_s"] < 1.5
    assert fell["sim_time_s"] < 1.5  # stopped at the fall
    assert fell["stop_reason"] == "fall" and fell["recovered"] is False
    assert math.isnan(fell["rest_time_s"]) and math.isnan(fell["recovery_time_s"])

    def broken(robot: Any, cfg: Any) -> Any:
        raise RuntimeError("controller exploded\non two lines")

    err = run_trial(_cfg(mini_path), controller_factory=broken).row
    assert err["status"] == "error"
    assert err["message"] == "RuntimeError: controller exploded on two lines"
    assert err["fell"] is None and math.isnan(err["max_com_excursion_m"])
    assert err["stop_reason"] == "exception" and err["recovered"] is None


class _NaNAfter(PDHold):
    """Stand-in that commands NaN torques from t = 0.15 s (MuJoCo then warns and resets)."""

    def tick(self, d: mujoco.MjData, state: Any, points: Any) -> Command:
        cmd = super().tick(d, state, points)
        if d.time >= 0.15:
            cmd.ctrl[:] = np.nan
        return cmd


def test_divergence_is_recorded(mini_path: str) -> None:
    # no settling: the stand-in reads MuJoCo's time, which is the trial clock only then
    cfg = _cfg(mini_path, settle_max=0.0)
    row = run_trial(cfg, controller_factory=lambda r, c: _NaNAfter(r, c)).row
    assert row["status"] == "diverged", row
    # NaN controls: MuJoCo zeroes them with a bad-ctrl warning at the step after the tick
    assert row["message"] == "MuJoCo warning badctrl (state reset or controls zeroed) at t=0.1510 s"
    assert row["fell"] is False and math.isnan(row["recovery_time_s"])
    assert row["stop_reason"] == "divergence" and row["recovered"] is False


def test_ticks_without_a_state_are_tolerated(
    mini_path: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    extract = StateExtractor.extract
    seen: list[Any] = []

    def every_other(self: StateExtractor, d: mujoco.MjData) -> Any:
        """The harness's extraction fails on every other tick (e.g. COM below the floor)."""
        if round(d.time / 0.001) % 2:
            raise estimators.InvalidState("com: below the floor (test)")
        return extract(self, d)

    class Spy(PDHold):
        def tick(self, d: mujoco.MjData, state: Any, points: Any) -> Command:
            seen.append((state is None, len(points)))
            return super().tick(d, state, points)

    monkeypatch.setattr(StateExtractor, "extract", every_other)
    # no settling: without a state every other tick the robot is never seen at rest
    cfg = _cfg(mini_path, settle_max=0.0)
    res = run_trial(cfg, controller_factory=lambda r, c: Spy(r, c), record=True)
    monkeypatch.setattr(StateExtractor, "extract", extract)
    assert seen[0] == (False, len(estimators.available())) and seen[1] == (True, 0)
    row, s = res.row, res.series
    assert row["status"] == "unsettled", row["message"]
    assert s is not None and len(s.t) == 400
    assert np.isnan(s.com_vel[1::2]).all() and np.isfinite(s.com_vel[0::2]).all()
    ref = run_trial(cfg, record=True).series  # same physics, every state present
    assert ref is not None
    np.testing.assert_allclose(s.com[1::2], ref.com[1::2], atol=1e-12)  # from subtree_com
