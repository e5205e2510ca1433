"""Room ``sensing``: what sensing (``--state-delay``, ``--state-noise``) adds to a control tick.

Timed round-robin in every repeat, from one control tick's data (``stand``, one step, then
``mj_step1``), each paired with one raw ``mj_step``; the estimators are left out (a tick
evaluates them once either way, on the true or on the sensed state):

- ``shadow_forward``: the shadow ``MjData`` alone: copy ``qpos``/``qvel`` in,
  ``mj_fwdPosition`` + ``mj_fwdVelocity`` (what a delay or joint noise costs the physics side);
- ``sense_delay``: :meth:`bench.sensing.Sensor.sense` with a 10 ms delay: the ring of
  measurements, the shadow's forward pass and the sensed state's extraction on it;
- ``sense_noise``: the same with every noise level on (joints and centroidal, no delay);
- ``sense_centroidal``: centroidal noise alone (no shadow: the draws and the noisy state).

What the harness pays on top of a trial without sensing is ``sense_*`` (its own true-state
extraction is paid anyway).
"""

from __future__ import annotations

import mujoco
import numpy as np

import models
from models.state import StateExtractor

from ..sensing import SensingConfig, Sensor
from .common import Block, Room, interleave, loop, paired, step_block

__all__ = ["run"]


def run(model: str = "atlas", *, calls: int = 200, repeats: int = 15) -> Room:
    """Time sensing on ``model`` against one raw ``mj_step`` in the same run.

    Args:
        model: A registered model name or an MJCF path (``models.load``).
        calls: Calls per timed block.
        repeats: Interleaved rounds; figures are medians over them.

    Returns:
        The room (figures keyed ``shadow_forward``, ``sense_delay``, ``sense_noise``,
        ``sense_centroidal``).
    """
    robot = models.load(model)
    m = robot.model
    d0 = robot.make_data("stand")
    d = mujoco.MjData(m)
    mujoco.mj_copyData(d, m, d0)
    mujoco.mj_step(m, d)
    mujoco.mj_step1(m, d)
    true = StateExtractor(robot).extract(d)
    dt = float(m.opt.timestep)
    delay = round(0.01 / dt) * dt
    noise = SensingConfig(com=0.005, com_vel=0.02, angular_momentum=0.5, cop=0.005, qpos=0.001,
                          qvel=0.02)  # fmt: skip
    sensors = {
        "sense_delay": Sensor(robot, SensingConfig(delay=delay), dt, 0, {}),
        "sense_noise": Sensor(robot, noise, dt, 0, {}),
        "sense_centroidal": Sensor(robot, SensingConfig(com=0.005, com_vel=0.02), dt, 0, {}),
    }
    sh = mujoco.MjData(m)

    def forward() -> None:
        sh.qpos[:] = d.qpos
        sh.qvel[:] = d.qvel
        mujoco.mj_fwdPosition(m, sh)
        mujoco.mj_fwdVelocity(m, sh)

    blocks: dict[str, Block] = {
        "mj_step": step_block(m, d0, calls),
        "shadow_forward": loop(forward, calls),
    }
    for key, sensor in sensors.items():
        blocks[key] = loop(lambda s=sensor: s.sense(d, true), calls)  # type: ignore[misc]
    samples = interleave(blocks, repeats)
    figures = paired(samples, [
        ("shadow_forward", "shadow MjData: fwdPosition + fwdVelocity"),
        ("sense_delay", "sense, 10 ms delay (ring, shadow, extraction)"),
        ("sense_noise", "sense, every noise level (shadow, draws)"),
        ("sense_centroidal", "sense, centroidal noise only (no shadow)"),
    ])  # fmt: skip
    info = {"nv": int(m.nv), "delay_s": delay, "calls": calls, "repeats": repeats}
    return Room(
        "sensing", f"{robot.info.name} (nv {m.nv}, {d.ncon} contacts)",
        float(np.median(samples["mj_step"]) * 1e6), figures,
        [f"medians of {repeats} interleaved rounds x {calls} calls; estimators not included"],
        info,
    )  # fmt: skip
