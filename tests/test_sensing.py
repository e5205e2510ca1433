"""Sensing (state delay and noise on what the controller and estimators see) and second pushes.

Physics checks: the delayed state is the true state of ``delay`` ago to 1e-12; the noise has
the requested standard deviation and zero mean within the sampling error; neither ever changes
the simulation of a controller that ignores what it is handed; a shadow ``MjData`` at delay 0
drives the controller bit for bit as the real data; a second push's impulse shows up in the
momentum; the lift-off trigger fires after a lift-off, never before.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

import estimators
from bench import schema
from bench.config import Push2Config, PushConfig, SensingConfig, TrialConfig, parse_push2
from bench.push import Push, SecondPush
from bench.sensing import Sensor, parse_state_noise
from bench.trial import _setup, run_trial
from controllers import Command
from models.state import StateExtractor


# -- controllers of these tests --------------------------------------------------------------------
class OpenLoop:
    """Ignores everything it is handed: a fixed torque profile of the time since its reset."""

    def __init__(self, robot: Any, cfg: Any) -> None:
        self.nu = robot.model.nu
        self.phase = np.linspace(0.0, 2.0 * math.pi, self.nu, endpoint=False)
        self.steps: list[Any] = []
        self.fallbacks: dict[str, int] = {}
        self.diverged = False
        self.t0 = 0.0
        self.calls = 0

    def reset(self, data: mujoco.MjData, stance: str) -> None:
        self.t0 = float(data.time)

    def tick(self, data: mujoco.MjData, state: Any, points: Any) -> Command:
        self.calls += 1
        t = self.calls * 1e-3  # its own count of ticks: not even the clock is read
        return Command(ctrl=20.0 * np.sin(5.0 * t + self.phase))


def open_loop(robot: Any, cfg: Any) -> OpenLoop:
    """Factory for ``test_sensing:open_loop``."""
    return OpenLoop(robot, cfg)


def _cfg(mini_path: str, **kw: Any) -> TrialConfig:
    """A short trial of the mini humanoid under the joint-PD stand-in of test_trial."""
    base: dict[str, Any] = {
        "model": mini_path,
        "push": PushConfig(kind="force", magnitude=60.0, duration=0.05, start=0.1),
        "duration": 0.4,
        "controller_name": "test_trial:standin",
    }
    base.update(kw)
    return TrialConfig(**base)


def _differing(a: dict[str, Any], b: dict[str, Any], skip: tuple[str, ...] = ()) -> list[str]:
    out = []
    for k in a:
        if k == "wall_time_s" or k in skip or k.startswith(skip):
            continue
        va, vb = a[k], b[k]
        if isinstance(va, float) and isinstance(vb, float) and math.isnan(va) and math.isnan(vb):
            continue
        if va != vb:
            out.append(k)
    return out


CONFIG_COLS = ("trial_id", "state_", "push2_")
NOISE = SensingConfig(com=0.004, com_vel=0.03, angular_momentum=0.2, cop=0.005, qpos=0.002,
                      qvel=0.04)  # fmt: skip


# -- configuration ---------------------------------------------------------------------------------
def test_parse_state_noise_and_its_spec_round_trip() -> None:
    levels = parse_state_noise("com=0.005, com_vel=0.02,angmom=1.5,qvel=0.05")
    assert levels == {"com": 0.005, "com_vel": 0.02, "angular_momentum": 1.5, "qvel": 0.05}
    cfg = SensingConfig(**levels)
    assert parse_state_noise(cfg.noise_spec()) == levels
    assert parse_state_noise("none") == {} and SensingConfig().noise_spec() == "none"
    assert SensingConfig.from_options(20, "qpos=0.001").delay == pytest.approx(0.02)


BAD = [
    (lambda: SensingConfig(delay=-0.01), "state_delay: must be a number in [0, 1000] ms, got -10"),
    (lambda: SensingConfig(qvel=-1.0), "state_noise.qvel: must be a finite number >= 0 [rad/s]"),
    (lambda: parse_state_noise("com=1,com=2"), "--state-noise: com given twice in 'com=1,com=2'"),
    (lambda: Push2Config(after="up"), "push2.after: unknown value 'up'; valid options: push, lift"),
    (lambda: Push2Config(delay=-1), "push2.delay: must be a finite number >= 0 [s], got -1"),
    (lambda: Push2Config(duration=0.0), "push2.duration: must be a finite number > 0 [s], got 0.0"),
    (lambda: parse_push2("after=push"), "--push2: magnitude missing in 'after=push'"),
    (lambda: parse_push2("magnitude=1,when=now"), "--push2: unknown key 'when'"),
]


@pytest.mark.parametrize(("build", "message"), BAD)  # fmt: skip
def test_bad_values_name_the_field(build: Any, message: str) -> None:
    with pytest.raises(Exception) as exc:
        build()
    assert str(exc.value).startswith(message)
    assert "\n" not in str(exc.value)


def test_trial_ids_of_trials_without_the_new_fields_are_unchanged() -> None:
    import hashlib
    import json

    from bench.config import LATER_FIELDS

    plain = TrialConfig(model="compact")
    d = plain.to_dict()
    assert d["sensing"] == SensingConfig().to_dict() and d["push2"] is None  # recorded ...
    for name in LATER_FIELDS:  # ... but hashed only when set: the old id (so are slopes)
        del d[name]
    old = hashlib.sha1(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    assert plain.trial_id == old[:16]
    delayed = TrialConfig(model="compact", sensing=SensingConfig(delay=0.01))
    pushed = TrialConfig(model="compact", push2=Push2Config(magnitude=0.0))
    assert len({plain.trial_id, delayed.trial_id, pushed.trial_id}) == 3
    for cfg in (delayed, pushed):
        assert TrialConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    # a second push's default duration leaves it the first push's time after its start
    assert pushed.duration == pytest.approx(plain.push.end + 0.1 + 4.0)


# -- the sensor on its own -------------------------------------------------------------------------
def _sensor_at_rest(mini_robot: Any, cfg: SensingConfig, seed: int = 0) -> tuple[Any, ...]:
    m = mini_robot.model
    d = mini_robot.make_data("stand")
    mujoco.mj_forward(m, d)
    true = StateExtractor(mini_robot).extract(d)
    sensor = Sensor(mini_robot, cfg, m.opt.timestep, seed, {"icp": estimators.get("icp")})
    return m, d, true, sensor


def test_noise_has_the_requested_std_and_zero_mean(mini_robot: Any) -> None:
    """Sample std within 5 standard errors: std(s)/s ~ 1/sqrt(2(n-1)) = 1.1 % for n = 4000."""
    n = 4000
    _, d, true, sensor = _sensor_at_rest(mini_robot, NOISE)
    assert sensor.shadow is not None
    qadr, dadr = sensor.qadr, sensor.dadr
    err: dict[str, list[np.ndarray]] = {k: [] for k in ("com", "com_vel", "L", "cop", "q", "v")}
    for _ in range(n):
        view, seen, points = sensor.sense(d, true)
        assert view is sensor.shadow and set(points) == {"icp"}
        err["q"].append(view.qpos[qadr] - d.qpos[qadr])
        err["v"].append(view.qvel[dadr] - d.qvel[dadr])
        # the centroidal levels come on top of what the noisy joints imply: take the
        # shadow's own noise-free centroidal state as the reference
        ex = sensor.extractor
        assert ex is not None
        mean_com, mean_vel, mean_l = ex.com.copy(), ex.com_vel.copy(), ex.angular_momentum.copy()
        err["com"].append(seen.com - mean_com)
        err["com_vel"].append(seen.com_vel - mean_vel)
        err["L"].append(seen.angular_momentum - mean_l)
        err["cop"].append(seen.cop - ex.contacts.cop)
    want = {"com": NOISE.com, "com_vel": NOISE.com_vel, "L": NOISE.angular_momentum,
            "cop": NOISE.cop, "q": NOISE.qpos, "v": NOISE.qvel}  # fmt: skip
    rel = 5.0 / math.sqrt(2.0 * (n - 1))
    for key, sigma in want.items():
        e = np.array(err[key])  # (n, axes)
        np.testing.assert_allclose(e.std(axis=0, ddof=1), sigma, rtol=rel, err_msg=key)
        assert np.all(np.abs(e.mean(axis=0)) < 5.0 * sigma / math.sqrt(n)), key
    # joint noise reaches the state through the kinematics: the COM seen moves with it
    assert not np.allclose(sensor.extractor.com, true.com, atol=1e-6)  # type: ignore[union-attr]


def test_noise_is_seeded(mini_robot: Any) -> None:
    def draws(seed: int) -> np.ndarray:
        _, d, true, sensor = _sensor_at_rest(mini_robot, NOISE, seed)
        return np.array([sensor.sense(d, true)[1].com for _ in range(5)])

    np.testing.assert_array_equal(draws(3), draws(3))
    assert not np.allclose(draws(3), draws(4))


def test_a_level_at_zero_leaves_the_other_levels_draws_alone(mini_robot: Any) -> None:
    a = _sensor_at_rest(mini_robot, SensingConfig(com=0.01))
    b = _sensor_at_rest(mini_robot, SensingConfig(com=0.01, qvel=0.0, com_vel=0.02))
    for _ in range(3):
        np.testing.assert_array_equal(a[3].sense(a[1], a[2])[1].com, b[3].sense(b[1], b[2])[1].com)


# -- whole trials ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("lag", "kw"),
    [
        (2, {}),  # the joint-PD stand-in (its gains do not stand much more delay: it diverges)
        (12, {"controller_name": "test_sensing:open_loop", "settle_max": 0.0, "duration": 0.3}),
    ],
)
def test_delayed_state_is_the_true_state_of_delay_ago(
    mini_path: str, lag: int, kw: dict[str, Any]
) -> None:
    """At tick t the estimators see the true state of t - D (to 1e-12), COP and ICP included."""
    cfg = _cfg(mini_path, sensing=SensingConfig(delay=lag * 1e-3), **kw)  # 1 ms ticks
    res = run_trial(cfg, record=True)
    assert res.row["status"] != "error", res.row["message"]
    assert res.row["state_delay_s"] == lag * 1e-3
    s = res.series
    assert s is not None and s.sensed and len(s.t) > 100
    for name, true in (("com", s.com), ("com_vel", s.com_vel), ("ang_mom", s.ang_mom)):
        np.testing.assert_allclose(s.sensed[name][lag:], true[:-lag], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.sensed["cop"][lag:], s.cop[:-lag], rtol=0, atol=1e-12)
    # the ICP each tick is that of the state 12 ticks before: com + v / omega, omega = sqrt(g/z)
    omega = np.sqrt(9.81 / s.com[:-lag, 2])
    icp = s.com[:-lag, :2] + s.com_vel[:-lag, :2] / omega[:, None]
    np.testing.assert_allclose(s.points["icp"][lag:, :2], icp, rtol=0, atol=1e-12)
    assert not np.allclose(s.sensed["com_vel"], s.com_vel)  # the push makes the lag visible
    frame = s.frame()
    assert {"sensed_com_x", "sensed_cop_y"} <= set(frame.columns)
    schema.validate(schema.to_frame([res.row]))


@pytest.mark.parametrize("reference", [False, True])
def test_a_shadow_at_delay_zero_drives_the_controller_as_the_real_data(
    mini_path: str, monkeypatch: pytest.MonkeyPatch, reference: bool
) -> None:
    """The shadow's forward pass gives the controller everything the real data does, bit for
    bit: the joint-PD stand-in, and the reference whole-body QP controller stepping on compact
    (mass matrix, bias, Jacobians and their derivatives, contacts for touchdown)."""
    cfg = _cfg(mini_path)
    if reference:
        cfg = TrialConfig(model="compact", push=PushConfig(magnitude=0.6, magnitude_unit="m/s",
                                                           direction=30.0))  # fmt: skip
    plain = run_trial(cfg, record=True)
    monkeypatch.setattr(SensingConfig, "on", property(lambda self: True))
    monkeypatch.setattr(SensingConfig, "shadow", property(lambda self: True))
    assert _setup(cfg).sensor is not None
    shadowed = run_trial(cfg, record=True)
    assert plain.row["n_steps"] == (1 if reference else 0)
    assert _differing(plain.row, shadowed.row) == []
    assert plain.series is not None and shadowed.series is not None
    np.testing.assert_array_equal(plain.series.qpos, shadowed.series.qpos)
    for name in ("com", "com_vel", "ang_mom"):
        np.testing.assert_array_equal(shadowed.series.sensed[name], getattr(plain.series, name))


def test_sensing_never_changes_the_physics_of_a_controller_that_ignores_it(mini_path: str) -> None:
    kw = {"controller_name": "test_sensing:open_loop", "settle_max": 0.0, "duration": 0.3}
    plain = run_trial(_cfg(mini_path, **kw), record=True)
    sensed = run_trial(_cfg(mini_path, **kw, sensing=dataclasses.replace(NOISE, delay=0.02)),
                       record=True)  # fmt: skip
    assert plain.series is not None and sensed.series is not None
    np.testing.assert_array_equal(plain.series.qpos, sensed.series.qpos)
    np.testing.assert_array_equal(plain.series.qvel, sensed.series.qvel)
    np.testing.assert_array_equal(plain.series.com, sensed.series.com)  # the true state
    changed = _differing(plain.row, sensed.row, CONFIG_COLS)
    assert changed and all(c.split("_")[0] in estimators.available() for c in changed), changed


def test_centroidal_noise_reaches_the_estimators_and_joint_noise_the_controller(
    mini_path: str,
) -> None:
    """The stand-in reads only the joints of its data: COM noise leaves its physics alone."""
    plain = run_trial(_cfg(mini_path), record=True)
    com_only = SensingConfig(com=0.01, com_vel=0.05, angular_momentum=0.5, cop=0.01)
    noisy = run_trial(_cfg(mini_path, sensing=com_only), record=True)
    assert plain.series is not None and noisy.series is not None
    np.testing.assert_array_equal(plain.series.qpos, noisy.series.qpos)
    assert not np.allclose(plain.series.points["icp"], noisy.series.points["icp"])
    jittery = run_trial(_cfg(mini_path, sensing=SensingConfig(qvel=0.02)), record=True)
    assert jittery.row["status"] != "error", jittery.row["message"]
    assert jittery.series is not None
    n = min(len(plain.series.t), len(jittery.series.t))
    assert not np.allclose(plain.series.qpos[:n], jittery.series.qpos[:n])


def test_same_seed_same_rows_another_seed_other_rows(mini_path: str) -> None:
    kw = {"sensing": NOISE, "perturbation": 0.0}  # the noise is then the only randomness
    a = run_trial(_cfg(mini_path, seed=5, **kw), record=True)
    b = run_trial(_cfg(mini_path, seed=5, **kw), record=True)
    c = run_trial(_cfg(mini_path, seed=6, **kw), record=True)
    assert _differing(a.row, b.row) == []
    assert a.series is not None and c.series is not None
    assert "max_com_excursion_m" in _differing(a.row, c.row)
    n = min(len(a.series.t), len(c.series.t))
    assert not np.allclose(a.series.sensed["com"][:n], c.series.sensed["com"][:n])


def test_a_delay_off_the_control_grid_is_refused(mini_path: str) -> None:
    row = run_trial(_cfg(mini_path, sensing=SensingConfig(delay=0.0025))).row
    assert row["status"] == "error"
    assert "state_delay: 2.5 ms is not a whole number of control periods of 1 ms" in row["message"]


@pytest.mark.slow
def test_a_large_delay_makes_a_push_no_easier() -> None:
    """Robust threshold (compact, forward, BalanceController) with 40 ms delay <= with none."""

    mags = (0.3, 0.6, 0.9, 1.2, 1.5)
    thr = {}
    for delay in (0.0, 0.04):
        ok = []
        for mag in mags:
            cfg = TrialConfig(model="compact", sensing=SensingConfig(delay=delay),
                              push=PushConfig(magnitude=mag, magnitude_unit="m/s"))  # fmt: skip
            ok.append(run_trial(cfg).row["status"] == "recovered")
        thr[delay] = max([0.0] + [m for i, m in enumerate(mags) if all(ok[: i + 1])])
    assert thr[0.04] <= thr[0.0], thr


# -- second pushes ---------------------------------------------------------------------------------
def test_a_second_push_of_nothing_changes_nothing(mini_path: str) -> None:
    plain = run_trial(_cfg(mini_path), record=True)
    nothing = Push2Config(after="push", delay=0.02, magnitude=0.0)
    again = run_trial(_cfg(mini_path, push2=nothing), record=True)
    assert again.row["push2_outcome"] == "applied" and again.row["push2_impulse_ns"] == 0.0
    assert _differing(plain.row, again.row, CONFIG_COLS) == []
    assert plain.series is not None and again.series is not None
    np.testing.assert_array_equal(plain.series.qpos, again.series.qpos)


def test_second_push_after_the_first_starts_on_time(mini_path: str) -> None:
    p2 = Push2Config(after="push", delay=0.03, magnitude=40.0, direction=90.0, duration=0.02)
    row = run_trial(_cfg(mini_path, push2=p2)).row
    assert row["push2_outcome"] == "applied"
    assert row["push2_trigger_s"] == pytest.approx(0.15, abs=1e-12)  # the first push's end
    assert row["push2_start_s"] == pytest.approx(0.18, abs=1e-12)
    assert row["push2_impulse_ns"] == pytest.approx(40.0 * 0.02, rel=1e-12)
    schema.validate(schema.to_frame([row]))


def test_second_push_impulse_shows_in_the_momentum(mini_robot: Any) -> None:
    """In zero gravity and in the air the momentum changes by F1 T1 + F2 T2 (internal forces
    cancel) up to the discrete integration's error. Tolerance: with p = m J(q) v and
    semi-implicit Euler, p_(k+1) - p_k = dt F + m (J(q_(k+1)) - J(q_k)) v_(k+1) - dt m Jdot v_k;
    the two last terms cancel to first order, leaving O(dt) of m |Jdot v| (the internal motion's
    share of the COM acceleration) per push: measured about 2e-3 of one impulse at dt = 1 ms
    and shrinking linearly with dt (test_trial), so 5e-3 of each impulse. Before the second push
    starts the momentum is the first push's alone."""
    m = mini_robot.model
    m.opt.gravity[:] = 0.0
    d = mini_robot.make_data("stand")
    d.qpos[2] += 1.0
    d.qvel[6:] = np.linspace(-0.3, 0.3, m.nv - 6)
    mujoco.mj_forward(m, d)
    mass = float(m.body_subtreemass[1])

    def momentum() -> np.ndarray:
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        return mass * d.subtree_linvel[1].copy()

    first = Push(PushConfig(magnitude=100.0, duration=0.04, start=0.01, body="torso"), m,
                 "pelvis", mass)  # fmt: skip
    p2 = Push2Config(after="push", delay=0.02, magnitude=150.0, direction=90.0, duration=0.03)
    second = SecondPush(p2, first, m, "pelvis", mass, ("left", "right"))
    assert second.push.k_start == 70  # 0.01 + 0.04 + 0.02 s
    p0 = momentum()
    for k in range(120):
        first.before_step(d, k)
        second.before_step(d, k)
        mujoco.mj_step(m, d)
        if k == 69:  # the last step before the second push
            np.testing.assert_allclose(momentum() - p0, [4.0, 0.0, 0.0], atol=5e-3 * 4.0)
    np.testing.assert_allclose(momentum() - p0, [4.0, 4.5, 0.0], atol=5e-3 * 4.5)
    assert not d.xfrc_applied.any()
    assert second.summary()["push2_start_s"] == pytest.approx(0.07)


def test_overlapping_pushes_on_one_body_add() -> None:
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><option timestep="0.001"/><worldbody><body name="b"><freejoint/>'
        '<geom size="0.1"/></body></worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    a = Push(PushConfig(magnitude=10.0, duration=0.01, start=0.0, body="b"), m, "b", 1.0)
    b = Push(PushConfig(magnitude=5.0, duration=0.01, start=0.005, direction=90.0, body="b"),
             m, "b", 1.0)  # fmt: skip
    seen = []
    for k in range(20):
        a.before_step(d, k)
        b.before_step(d, k)
        seen.append(d.xfrc_applied[1, :3].copy())
    np.testing.assert_allclose(seen[0], [10, 0, 0])
    np.testing.assert_allclose(seen[7], [10, 5, 0], atol=1e-12)
    np.testing.assert_allclose(seen[12], [0, 5, 0], atol=1e-12)
    np.testing.assert_allclose(seen[19], [0, 0, 0], atol=1e-12)


def _liftoff(mini_robot: Any, delay: float = 0.01) -> SecondPush:
    m = mini_robot.model
    first = Push(PushConfig(magnitude=1.0, start=0.1), m, "pelvis", 50.0)  # step 100
    spec = Push2Config(after="liftoff", delay=delay, magnitude=1.0)
    return SecondPush(spec, first, m, "pelvis", 50.0, ("left", "right"))


def test_liftoff_trigger_fires_after_a_liftoff_never_before(mini_robot: Any) -> None:
    both, left, right, none = ([True, True], [True, False], [False, True], [False, False])
    p = _liftoff(mini_robot)
    for k in range(0, 100):  # lift-offs before the first push do not count
        p.observe(k, right if k % 10 == 5 else both)
    assert p.k_fire is None
    for k in range(100, 150):  # standing: nothing
        p.observe(k, both)
    assert p.k_fire is None and p.summary()["push2_outcome"] == "no_liftoff"
    p.observe(150, left)  # the right foot lifts off
    assert (p.k_fire, p.foot) == (150, "right") and p.push.k_start == 160
    p.observe(151, none)  # only the first lift-off counts
    assert (p.k_fire, p.foot) == (150, "right")
    assert p.summary()["push2_outcome"] == "not_reached"
    p.before_step(mujoco.MjData(mini_robot.model), 160)
    assert p.summary()["push2_outcome"] == "applied" and p.summary()["push2_foot"] == "right"
    # single support from the start: the foot already in the air is no lift-off
    q = _liftoff(mini_robot, delay=0.0)
    for k in range(100, 140):
        q.observe(k, left)
    assert q.k_fire is None
    q.observe(140, none)
    assert (q.k_fire, q.foot) == (140, "left") and q.push.k_start == 141  # the next step


def test_liftoff_trigger_in_a_stepping_trial() -> None:
    """On compact under the reference controller: the harness's lift-off (from the contacts)
    lies between the controller's first step trigger and its touchdown, on the swing foot."""
    p2 = Push2Config(after="liftoff", delay=0.05, magnitude=0.2, direction=90.0,
                     magnitude_unit="m/s")  # fmt: skip
    cfg = TrialConfig(model="compact", push=PushConfig(magnitude=0.5, magnitude_unit="m/s"),
                      push2=p2)  # fmt: skip
    res = run_trial(cfg, record=True)
    row, steps = res.row, res.steps
    assert row["status"] != "error", row["message"]
    assert row["push2_outcome"] == "applied" and steps
    first = steps[0]
    assert cfg.push.start <= first.t_trigger <= row["push2_trigger_s"] < first.t_touchdown
    assert row["push2_foot"] == first.foot
    assert row["push2_start_s"] - row["push2_trigger_s"] == pytest.approx(0.05, abs=1.5e-3)
    # without a step there is no lift-off, and no second push
    quiet = TrialConfig(model="compact", push=PushConfig(magnitude=0.1, magnitude_unit="m/s"),
                        push2=p2, stepping=False, duration=1.5)  # fmt: skip
    row = run_trial(quiet).row
    assert row["push2_outcome"] == "no_liftoff" and math.isnan(row["push2_start_s"])


# -- the command line ------------------------------------------------------------------------------
ROOT = Path(__file__).resolve().parents[1]


def _bench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python -m bench`` of this checkout (not an installed one), the tests' plug-ins found."""
    path = os.pathsep.join([str(ROOT), str(ROOT / "tests")])
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, text=True,
                          capture_output=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": path})  # fmt: skip


CLI_BAD = [
    (["trial", "--state-delay", "-5"],
     "bench trial: error: --state-delay: expected a number of milliseconds >= 0, got -5.0"),
    (["trial", "--state-delay", "2.5", "--model", "compact"],
     "bench trial: error: state_delay: 2.5 ms is not a whole number of control periods of 1 ms; "
     "valid: multiples of 1 ms"),
    (["run", "--state-noise", "com=0.01,imu=2"],
     "bench run: error: --state-noise: unknown quantity 'imu'; expected KEY=STD pairs separated "
     "by commas (e.g. com=0.005,com_vel=0.02,qvel=0.05) with keys com, com_vel, angmom, cop, "
     "qpos, qvel (SI: m, m/s, kg m^2/s, m, rad, rad/s), or none"),
    (["run", "--state-noise", "qvel=-1"],
     "bench run: error: --state-noise: qvel: must be a finite number >= 0 [rad/s], got '-1'"),
    (["run", "--push2", "after=touchdown,magnitude=0.3"],
     "bench run: error: push2.after: unknown value 'touchdown'; valid options: push, liftoff"),
    (["trial", "--push2", "magnitude=0.3,body=tail", "--model", "compact"],
     "bench trial: error: push2.body: unknown body 'tail'; valid options: pelvis, torso"),
    (["trial", "--push", "velocity", "--push2", "magnitude=0.3,unit=N"],
     "bench trial: error: push2.magnitude_unit: unknown value 'N' for a velocity push; valid "
     "options: m/s (mps = m/s)"),
]  # fmt: skip


@pytest.mark.parametrize(("args", "message"), CLI_BAD)
def test_cli_bad_sensing_and_push2_values_are_one_line_and_status_2(
    tmp_path: Path, args: list[str], message: str
) -> None:
    res = _bench(*args, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), res.stderr
    assert not list(tmp_path.iterdir())  # nothing left behind


def test_cli_run_records_sensing_and_the_second_push(tmp_path: Path, mini_path: str) -> None:
    out = tmp_path / "r"
    args = ["run", "--model", mini_path, "--controller", "test_trial:standin", "--directions",
            "0,", "--magnitudes", "60", "--magnitude-unit", "N", "--push-duration", "0.05",
            "--push-start", "0.1", "--duration", "0.4", "--state-delay", "2",
            "--state-noise", "com=0.001,qvel=0.01", "--push2",
            "after=push,delay=0.01,magnitude=20,direction=90,duration=0.02", "--out", str(out),
            "--workers", "1", "--no-progress", "--no-report"]  # fmt: skip
    res = _bench(*args, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    run = json.loads((out / "run.json").read_text())
    sweep = run["sweep"]
    assert sweep["sensing"] == {**SensingConfig().to_dict(), "com": 0.001, "qvel": 0.01,
                                "delay": 0.002}  # fmt: skip
    assert sweep["push2"] == dataclasses.asdict(Push2Config(
        after="push", delay=0.01, magnitude=20.0, direction=90.0, duration=0.02, kind="force",
        magnitude_unit="N"))  # fmt: skip
    df = schema.read_table(out)
    row = df.iloc[0]
    assert row["state_delay_s"] == 0.002 and row["state_noise_qvel_radps"] == 0.01
    assert row["push2_after"] == "push" and row["push2_outcome"] == "applied"
    assert row["push2_start_s"] == pytest.approx(0.16) and row["push2_impulse_ns"] == 0.4
    # the run.json is a configuration: the same sweep again, row for row
    from bench.cli import parse_run_args, sweep_from_args
    from bench.config import SweepConfig

    again = sweep_from_args(parse_run_args(["run", "--config", str(out / "run.json")]))
    assert again == SweepConfig.from_dict(sweep)
    assert [t.trial_id for t in again.trials()] == df["trial_id"].tolist()
    # the report says what the controller saw and what became of the second push
    from bench.report import make_report

    text = make_report(out, series=False).markdown.read_text()
    assert ("Sensing: the controller and the estimators saw the state of 2 ms ago, noise (std "
            "per axis, SI) com=0.001,qvel=0.01") in text  # fmt: skip
    assert "Second push: 20 N toward 90 deg, 0.01 s after the first push; applied 1" in text


def test_the_sensing_perf_room_pairs_every_figure_with_mj_step() -> None:
    from bench.perf import ROOMS
    from bench.perf import sensing as room

    assert "sensing" in ROOMS
    r = room.run("compact", calls=5, repeats=2)
    keys = {f.key for f in r.figures}
    assert keys == {"shadow_forward", "sense_delay", "sense_noise", "sense_centroidal"}
    assert all(math.isfinite(r.figure(k).ratio) and r.figure(k).ratio > 0 for k in keys)


def test_a_table_written_before_the_new_columns_still_reads(tmp_path: Path, mini_path: str) -> None:
    row = run_trial(_cfg(mini_path)).row
    old = {k: v for k, v in row.items() if k not in schema.LATER_COLUMNS}
    assert len(old) == len(row) - 24  # 22 sensing and second-push columns, 2 of slopes
    df = schema.to_frame([old])
    assert df["state_delay_s"].tolist() == [0.0] and df["push2_outcome"].tolist() == [""]
    schema.write_table(df, tmp_path / "trials.parquet")
    import pandas as pd

    pd.testing.assert_frame_equal(schema.read_table(tmp_path), schema.to_frame([row]))


def test_a_sweep_written_before_sensing_resumes(tmp_path: Path, mini_path: str) -> None:
    from bench.config import SweepConfig
    from bench.sweep import run_sweep

    sweep = SweepConfig(models=(mini_path,), controller_name="test_trial:standin",
                        magnitudes=(60.0,), magnitude_unit="N", directions=(0.0,),
                        push_duration=0.05, push_start=0.1, duration=0.4)  # fmt: skip
    out = tmp_path / "r"
    run_sweep(sweep, out, workers=1, progress=False)
    run = json.loads((out / "run.json").read_text())
    del run["sweep"]["sensing"], run["sweep"]["push2"]  # as an older pushbench wrote it
    (out / "run.json").write_text(json.dumps(run))
    again = run_sweep(sweep, out, workers=1, progress=False)
    assert (again.n_run, again.n_skipped) == (0, 1)
    with pytest.raises(Exception, match=r"sensing\.delay: 0\.0 there, 0\.01 now"):
        run_sweep(dataclasses.replace(sweep, sensing=SensingConfig(delay=0.01)), out,
                  workers=1, progress=False)  # fmt: skip
