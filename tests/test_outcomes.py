"""Honest outcomes: at rest or not, trials that stop when decided, settling, scaled pushes.

The rest rule (``shared/reference/capturability.md``): horizontal COM speed below
``SETTLE_SPEED`` and the COM projection inside the support polygon, held ``REST_HOLD``
continuously, after the push has ended. The stand-in controller is the joint PD hold of
``test_trial.py`` on the small synthetic humanoid of ``conftest.py``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from test_trial import PDHold, _floating

from bench import scoring
from bench.config import PushConfig, TrialConfig
from bench.push import Push
from bench.trial import Series, run_trial
from controllers import Command
from estimators.errors import ConfigError

HOLD, V_REST = scoring.REST_HOLD, scoring.SETTLE_SPEED


def _cfg(mini_path: str, **kw: Any) -> TrialConfig:
    base: dict[str, Any] = {"model": mini_path, "controller_name": "test_trial:standin"}
    base.update(kw)
    return TrialConfig(**base)


def _speed(s: Series) -> np.ndarray:
    return np.hypot(s.com_vel[:, 0], s.com_vel[:, 1])


def _rest_condition(s: Series) -> np.ndarray:
    return (_speed(s) < V_REST) & (s.support_dist > 0.0)


# -- the rule on constructed series ---------------------------------------------------------------
def test_rest_watch_needs_the_condition_held_continuously() -> None:
    dt = 0.01
    t = np.arange(0.0, 3.0, dt)
    ok = (t >= 0.5) & ~((t > 1.2) & (t < 1.25))  # at rest from 0.5 s, a break at 1.2-1.25 s
    speed = np.where(ok, 0.01, 0.2)
    dist = np.full(len(t), 0.05)
    # the first run (0.5 .. 1.2 s) lasts 0.7 s >= 0.5 s: at rest from 0.5 s, confirmed at 1.0 s
    assert scoring.rest_time(t, speed, dist, t_from=0.3) == pytest.approx(0.5)
    # runs may only start after the push end: from 0.6 s the run is 0.6 .. 1.2 s
    assert scoring.rest_time(t, speed, dist, t_from=0.6) == pytest.approx(0.6)
    # from 0.8 s the run before the break is 0.4 s < 0.5 s: the next one (from 1.25 s) counts
    assert scoring.rest_time(t, speed, dist, t_from=0.8) == pytest.approx(1.25)
    # slow, but outside the support polygon: never at rest
    assert math.isnan(scoring.rest_time(t, speed, -dist, t_from=0.0))
    # NaN state (no state extracted this tick) is not at rest
    assert not scoring.at_rest(math.nan, 0.1) and not scoring.at_rest(0.0, math.nan)


def test_robust_threshold_counts_recovered_only() -> None:
    # an unsettled trial is not a pass: the threshold stops below it
    outcomes = [(0.1, "recovered"), (0.2, "unsettled"), (0.3, "recovered")]
    assert scoring.robust_threshold(outcomes) == 0.1
    # with seeds: one unsettled seed at 0.2 fails 0.2 for all
    seeds = [(0.1, "recovered"), (0.1, "recovered"), (0.2, "recovered"), (0.2, "unsettled")]
    assert scoring.robust_threshold(seeds) == 0.1
    for bad in ("unsettled", "fell", "diverged", "error", "ok"):
        assert scoring.robust_threshold([(0.1, bad), (0.2, "recovered")]) == 0.0
    # the boolean `recovered` column gives the same answer
    assert scoring.robust_threshold([(0.1, True), (0.2, False), (0.3, True)]) == 0.1
    assert scoring.robust_threshold([(m, "recovered") for m in (0.3, 0.1, 0.2)]) == 0.3


# -- whole trials ---------------------------------------------------------------------------------
def test_still_moving_at_the_maximum_time_is_unsettled(mini_path: str) -> None:
    # 400 N for 0.05 s on 50.4 kg: 0.4 m/s of COM velocity, and the trial ends 0.1 s later
    push = PushConfig(kind="force", magnitude=400.0, duration=0.05, start=0.1)
    res = run_trial(_cfg(mini_path, push=push, duration=0.25), record=True)
    row, s = res.row, res.series
    assert s is not None
    assert _speed(s)[-1] > V_REST  # the premise: the robot is still moving at its end
    assert row["status"] == "unsettled" and row["stop_reason"] == "max_time"
    assert row["recovered"] is False and row["fell"] is False
    assert math.isnan(row["rest_time_s"]) and math.isnan(row["recovery_time_s"])
    assert row["sim_time_s"] == pytest.approx(0.25, abs=2e-3)  # ran to its maximum time
    assert row["ref_kind"] != "rest"  # no rest reference for the predictions


def test_at_rest_for_less_than_the_hold_is_still_unsettled(mini_path: str) -> None:
    # no push at all, but the maximum time leaves less than REST_HOLD after the push end
    push = PushConfig(kind="force", magnitude=0.0, duration=0.05, start=0.1)
    res = run_trial(_cfg(mini_path, push=push, duration=0.15 + 0.6 * HOLD), record=True)
    assert res.series is not None and _rest_condition(res.series)[-1]  # quiet at the end
    assert res.row["status"] == "unsettled"


def test_a_quiet_stance_is_recovered_early_and_its_rest_time_follows_the_rule(
    mini_path: str,
) -> None:
    push = PushConfig(kind="force", magnitude=0.0, duration=0.05, start=0.1)  # zero push
    cfg = _cfg(mini_path, push=push)
    assert cfg.duration == pytest.approx(0.1 + 4.0)  # default: push start + 4 s
    res = run_trial(cfg, record=True)
    row, s = res.row, res.series
    assert s is not None
    assert row["status"] == "recovered" and row["stop_reason"] == "at_rest", row["message"]
    assert row["recovered"] is True and row["fell"] is False
    t_end, rest = push.end, row["rest_time_s"]
    dt = float(np.diff(s.t[:2])[0])
    # the rule: the condition holds from rest_time to the stop, for REST_HOLD, after the push end
    assert rest >= t_end - 1e-9
    i0 = int(np.searchsorted(s.t, rest - 1e-9))
    assert _rest_condition(s)[i0:].all()
    assert s.t[-1] - rest == pytest.approx(HOLD, abs=dt)
    if rest > t_end + 1e-9:  # the run started after the push end: the tick before broke it
        assert not _rest_condition(s)[i0 - 1]
    # the trial stopped there, well before its maximum time
    assert row["sim_time_s"] == pytest.approx(s.t[-1] + dt, abs=1e-9)
    assert row["sim_time_s"] < 0.5 * row["duration_s"]
    # the recovery time is the same rule seen from the push start; the series' scoring agrees
    assert row["recovery_time_s"] == pytest.approx(rest - push.start, abs=1e-9)
    speed = _speed(s)
    assert scoring.rest_time(s.t, speed, s.support_dist, t_end) == pytest.approx(rest)
    assert scoring.recovery_time(s.t, s.support_dist > 0, speed, push.start, t_end) == (
        pytest.approx(row["recovery_time_s"])
    )
    assert row["ref_kind"] == "rest"


def test_the_push_starts_from_rest_after_settling(mini_path: str) -> None:
    # under this PD hold the keyframe is not at rest (the robot sways for about a second)
    no_settle = run_trial(_cfg(mini_path, settle_max=0.0, duration=0.4), record=True).series
    assert no_settle is not None and _speed(no_settle).max() > V_REST
    push = PushConfig(kind="force", magnitude=0.3, magnitude_unit="m/s", duration=0.05, start=0.2)
    res = run_trial(_cfg(mini_path, push=push, duration=0.3), record=True)
    row, s = res.row, res.series
    assert s is not None
    assert row["settle_time_s"] > HOLD  # it had to settle, longer than the hold alone
    before = s.t < push.start - 1e-9
    assert _rest_condition(s)[before].all()  # at rest from the clock's start to the push
    assert s.t[0] == 0.0  # the trial clock starts at the end of settling


class _Tipper(PDHold):
    """Stand-in that holds its pose but drives both ankles forward: it tips over."""

    def tick(self, d: mujoco.MjData, state: Any, points: Any) -> Command:
        cmd = super().tick(d, state, points)
        m = self.m
        ankles = [
            i for i in range(m.nu) if m.joint(m.actuator_trnid[i, 0]).name.endswith("ankle_y")
        ]
        cmd.ctrl[ankles] = 0.5 * self.lim[ankles]
        return cmd


def test_a_robot_that_cannot_settle_fails_with_the_reason(mini_path: str) -> None:
    row = run_trial(_cfg(mini_path), controller_factory=lambda r, c: _Tipper(r, c)).row
    assert row["status"] == "error" and row["stop_reason"] == "not_settled"
    assert row["message"].startswith("not settled: fell while settling from the keyframe")
    assert 0.0 < row["settle_time_s"] < 3.0
    slow = run_trial(_cfg(mini_path, settle_max=0.6)).row  # the PD hold needs longer than that
    assert slow["stop_reason"] == "not_settled"
    assert "not at rest 0.5 s within settle_max 0.6 s" in slow["message"]


def test_the_model_timestep_is_kept_unless_asked(tmp_path: Path) -> None:
    from conftest import mini_xml

    path = tmp_path / "mini2ms.xml"
    path.write_text(mini_xml().replace('<option timestep="0.001"/>', '<option timestep="0.002"/>'))
    cfg = TrialConfig(model=str(path), controller_name="test_trial:standin", duration=0.4,
                      settle_max=0.0)  # fmt: skip
    assert cfg.timestep is None
    row = run_trial(cfg).row
    assert (row["timestep_s"], row["control_rate_hz"]) == (0.002, 500.0), row["message"]
    row = run_trial(TrialConfig(**{**cfg.to_dict(), "timestep": 0.001, "push": cfg.push})).row
    assert (row["timestep_s"], row["control_rate_hz"]) == (0.001, 1000.0)
    # a control rate above the model's physics rate is named when the model is known
    with pytest.raises(ConfigError, match="control_rate: 1000 Hz is faster than the physics"):
        TrialConfig(model=str(path), control_rate=1000.0).resolved(0.002)


# -- pushes given as the COM velocity change they imply -------------------------------------------
@pytest.mark.parametrize(("dt", "duration"), [(1e-3, 0.1), (1e-3, 0.0537), (2.3e-3, 0.05)])
def test_force_given_in_mps_gives_impulse_over_mass_equal_to_the_request(
    mini_robot: Any, dt: float, duration: float
) -> None:
    m = mini_robot.model
    m.opt.timestep = dt
    mass = float(np.sum(m.body_mass))
    spec = PushConfig(kind="force", magnitude=0.37, magnitude_unit="mps", duration=duration)
    assert spec.unit == "m/s"
    push = Push(spec, m, "pelvis", mass)
    applied = push.n_steps * dt
    assert push.impulse / mass == pytest.approx(0.37, rel=1e-12)
    assert push.dv_implied == pytest.approx(0.37, rel=1e-12)
    assert push.force_n * applied == pytest.approx(push.impulse, rel=1e-12)
    # the same request in N: the force that the m/s request computed gives the same impulse
    same = Push(PushConfig(kind="force", magnitude=push.force_n, duration=duration), m, "pelvis",
                mass)  # fmt: skip
    assert same.impulse == pytest.approx(push.impulse, rel=1e-12)


def test_force_given_in_mps_changes_the_com_velocity_by_it(mini_robot: Any) -> None:
    m, d, mass = _floating(mini_robot)  # zero gravity, off the floor: only the push acts
    spec = PushConfig(kind="force", direction=90.0, magnitude=0.25, magnitude_unit="m/s",
                      duration=0.05, start=0.0, body="torso")  # fmt: skip
    push = Push(spec, m, "pelvis", mass)
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    v0 = d.subtree_linvel[1].copy()
    for k in range(80):
        push.before_step(d, k)
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    dv = d.subtree_linvel[1] - v0
    # momentum conservation, up to the O(dt) integration error (see test_trial.py)
    np.testing.assert_allclose(dv, [0.0, 0.25, 0.0], atol=5e-3 * 0.25)


def test_push_units_are_validated_and_recorded(mini_path: str) -> None:
    assert PushConfig(kind="velocity", magnitude=0.4).unit == "m/s" and PushConfig().unit == "N"
    with pytest.raises(ConfigError, match=r"^magnitude_unit: unknown value 'N' for a velocity"):
        PushConfig(kind="velocity", magnitude_unit="N")
    with pytest.raises(ConfigError, match="not a plausible COM velocity change"):
        PushConfig(kind="force", magnitude=400.0, magnitude_unit="m/s")
    a = _cfg(mini_path, push=PushConfig(magnitude=0.3, magnitude_unit="m/s"))
    b = _cfg(mini_path, push=PushConfig(magnitude=0.3, magnitude_unit="N"))
    assert a.trial_id != b.trial_id  # the unit is part of the trial
    push = PushConfig(magnitude=0.3, magnitude_unit="m/s", duration=0.05, start=0.1)
    row = run_trial(_cfg(mini_path, push=push, duration=0.3)).row
    assert row["magnitude_unit"] == "m/s" and row["push_dv_mps"] == pytest.approx(0.3, rel=1e-12)
    assert row["push_force_n"] == pytest.approx(0.3 * row["mass_kg"] / 0.05, rel=1e-9)
