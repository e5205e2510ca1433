"""The results table: columns, dtypes and units as data, checked on write and on read.

One row per trial. :data:`BASE_COLUMNS` plus one group of :func:`estimator_columns` per
registered estimator (:func:`columns`) is the single source of truth; :func:`markdown` generates the
documentation (``bench schema`` prints it; README's "Results schema" section is its output).
:func:`validate` raises :class:`ResultsSchemaError` with messages in the style of qpbenchmark
(``'"fell" column has some non-boolean values'``).

Dtypes are pandas nullable dtypes so that an ``error`` row can leave its outcome empty:
``boolean``, ``Int64``, ``float64`` (NaN = not applicable / not measured), ``string``.

Outcomes (:data:`STATUSES`, ``bench.scoring``): ``recovered`` (at rest after the push, before the
maximum time), ``unsettled`` (neither fallen nor at rest at the maximum time: not recovered),
``fell``, ``diverged``, ``error``; only ``recovered`` counts toward a robust threshold.
"""


from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import estimators
import models
from estimators.errors import ConfigError

from .config import MAGNITUDE_UNITS, PUSH2_TRIGGERS, PUSH_KINDS
from .push import PUSH2_OUTCOMES
from .scoring import MEASURE_DELAY, REST_HOLD, SETTLE_SPEED, STATUSES, STOP_REASONS

DELAY_MS = f"{MEASURE_DELAY * 1e3:g} ms"  # "20 ms"
#: The rest condition, as the documentation states it.
REST = (
    f"horizontal COM speed < {SETTLE_SPEED:g} m/s and the COM projection inside the support "
    f"polygon, held {REST_HOLD:g} s"
)

__all__ = [
    "BASE_COLUMNS",
    "COLUMNS",
    "DELAY_MS",
    "ESTIMATOR_SUFFIXES",
    "LATER_COLUMNS",
    "STATUSES",
    "STOP_REASONS",
    "Column",
    "ResultsSchemaError",
    "columns",
    "estimator_columns",
    "estimators_in",
    "markdown",
    "names",
    "read_table",
    "to_frame",
    "validate",
    "write_table",
]

FORMATS = ("parquet", "csv")


class ResultsSchemaError(ConfigError):
    """A results table that does not match :data:`COLUMNS` (names the column and the fault)."""


@dataclass(frozen=True)
class Column:
    """One column of the results table.

    Args:
        name: Column name.
        dtype: pandas dtype: ``"boolean"``, ``"Int64"``, ``"float64"`` or ``"string"``.
        unit: Unit (``"-"`` when dimensionless or categorical).
        description: What it holds.
        nullable: Whether missing values are allowed (error rows, not-applicable measures).
        choices: Allowed values for a categorical string column.

    """

    name: str
    dtype: str
    unit: str
    description: str
    nullable: bool = True
    choices: tuple[str, ...] | None = None


#: The per-estimator columns are ``<estimator>_<suffix>``, one group per registered estimator
#: (the number of estimators is not fixed: a sixth one registered gets its own four columns).
ESTIMATOR_SUFFIXES = ("step_call_s", "pred_x", "pred_y", "pred_err_m")


def estimator_columns(e: str) -> list[Column]:
    """The four columns of estimator ``e`` (see :data:`ESTIMATOR_SUFFIXES`)."""
    return [
        Column(
            f"{e}_step_call_s",
            "float64",
            "s",
            f"first time after the push start at which {e} said a step is required "
            "(NaN: never)",
        ),
        Column(
            f"{e}_pred_x",
            "float64",
            "m",
            f"{e}'s point x at the reference tick (trigger tick of the first step, else "
            f"push end + {DELAY_MS})",
        ),
        Column(f"{e}_pred_y", "float64", "m", f"{e}'s point y at the reference tick"),
        Column(
            f"{e}_pred_err_m",
            "float64",
            "m",
            f"horizontal distance from {e}'s point to the reference location (ref_x, ref_y)",
        ),
    ]


BASE_COLUMNS: tuple[Column, ...] = (
    Column("trial_id", "string", "-", "stable hash of the trial configuration", nullable=False),
    Column(
        "index", "Int64", "-", "position of the trial in the sweep's fixed order", nullable=False
    ),
    Column("model", "string", "-", "robot model (registry name or MJCF path)", nullable=False),
    Column(
        "stance", "string", "-", "initial stance", nullable=False, choices=tuple(models.STANCES)
    ),
    Column("estimator", "string", "-", "estimator driving the controller", nullable=False),
    Column("policy", "string", "-", "balance policy (com | estimator)", nullable=False),
    Column("stepping", "boolean", "-", "stepping allowed", nullable=False),
    Column(
        "push_kind",
        "string",
        "-",
        "force (N x s at a body COM) | velocity (pelvis dv)",
        nullable=False,
        choices=PUSH_KINDS,
    ),
    Column("push_body", "string", "-", "body pushed (force) or the free-joint body (velocity)"),
    Column(
        "direction_deg",
        "float64",
        "deg",
        "push direction, 0 = +x forward, 90 = +y left",
        nullable=False,
    ),
    Column(
        "magnitude",
        "float64",
        "N | m/s",
        "push magnitude as given, in magnitude_unit",
        nullable=False,
    ),
    Column(
        "magnitude_unit",
        "string",
        "-",
        "N (a force) | m/s (the COM velocity change: a velocity push, or a force push of "
        "magnitude x mass / duration)",
        nullable=False,
        choices=MAGNITUDE_UNITS,
    ),
    Column(
        "push_duration_s", "float64", "s", "force duration (0 for velocity pushes)", nullable=False
    ),
    Column(
        "push_start_s", "float64", "s", "push start on the trial clock (0 = end of settling)",
        nullable=False,
    ),
    Column(
        "push2_after",
        "string",
        "-",
        "second push timed after: push (the first push's end) | liftoff (the first foot "
        "lift-off after the first push's start) | empty: no second push",
        choices=(*PUSH2_TRIGGERS, ""),
    ),
    Column("push2_delay_s", "float64", "s", "second push's delay after its trigger"),
    Column("push2_kind", "string", "-", "second push's kind (force | velocity)"),
    Column("push2_direction_deg", "float64", "deg", "second push's direction (world)"),
    Column("push2_magnitude", "float64", "N | m/s", "second push's magnitude, in its unit"),
    Column("push2_magnitude_unit", "string", "-", "second push's unit (N | m/s)"),
    Column("push2_duration_s", "float64", "s", "second push's force duration"),
    Column("push2_body", "string", "-", "body the second push acts on"),
    Column(
        "seed",
        "Int64",
        "-",
        "seed of the initial joint-velocity perturbation and of the sensing noise",
        nullable=False,
    ),
    Column(
        "state_delay_s",
        "float64",
        "s",
        "delay of the state the controller and the estimators see (0: now)",
    ),
    Column("state_noise_com_m", "float64", "m", "std of the noise on the sensed COM"),
    Column("state_noise_com_vel_mps", "float64", "m/s", "std of the noise on the COM velocity"),
    Column(
        "state_noise_angmom", "float64", "kg m^2/s", "std of the noise on the angular momentum"
    ),
    Column("state_noise_cop_m", "float64", "m", "std of the noise on the sensed COP"),
    Column("state_noise_qpos_rad", "float64", "rad", "std of the noise on joint positions"),
    Column("state_noise_qvel_radps", "float64", "rad/s", "std of the noise on joint velocities"),
    Column(
        "timestep_s",
        "float64",
        "s",
        "physics timestep used: the model's own unless asked (NaN: the model never loaded)",
    ),
    Column(
        "control_rate_hz",
        "float64",
        "Hz",
        "control rate used (ticks hold torques over substeps; NaN: the model never loaded)",
    ),
    Column(
        "duration_s",
        "float64",
        "s",
        "maximum time on the trial clock (the trial stops earlier once decided)",
        nullable=False,
    ),
    Column(
        "settle_max_s",
        "float64",
        "s",
        "cap on the settling from the keyframe before the clock starts (0: none)",
        nullable=False,
    ),
    Column("slope_deg", "float64", "deg", "floor slope (0: level)", nullable=False),
    Column(
        "slope_direction_deg",
        "float64",
        "deg",
        "azimuth of the floor's uphill direction (0 = +x; a push at this direction is uphill)",
        nullable=False,
    ),
    Column("mass_kg", "float64", "kg", "total robot mass"),
    Column("push_force_n", "float64", "N", "force applied (0 for velocity pushes)"),
    Column(
        "impulse_ns",
        "float64",
        "N s",
        "push impulse actually applied (force x steps x dt, or mass x dv)",
    ),
    Column(
        "push_dv_mps",
        "float64",
        "m/s",
        "COM velocity change the impulse implies (impulse / total mass)",
    ),
    Column(
        "push2_outcome",
        "string",
        "-",
        "what became of the second push: applied | no_liftoff (no lift-off before the trial "
        "ended) | not_reached (triggered, the trial ended first) | empty: none",
        choices=PUSH2_OUTCOMES,
    ),
    Column(
        "push2_trigger_s",
        "float64",
        "s",
        "time of the second push's trigger on the trial clock (the lift-off or the first "
        "push's end; NaN: never)",
    ),
    Column("push2_start_s", "float64", "s", "time the second push started (NaN: never)"),
    Column("push2_foot", "string", "-", "foot whose lift-off triggered the second push"),
    Column("push2_force_n", "float64", "N", "second push's force (0 for velocity pushes)"),
    Column("push2_impulse_ns", "float64", "N s", "second push's impulse (as scheduled)"),
    Column("push2_dv_mps", "float64", "m/s", "COM velocity change the second impulse implies"),
    Column(
        "com_dv_measured_mps",
        "float64",
        "m/s",
        "COM velocity change along the push direction actually produced, measured "
        f"{DELAY_MS} after the push end relative to just before the push",
    ),
    Column(
        "status",
        "string",
        "-",
        f"recovered (at rest: {REST}, after the push, before the maximum time) | unsettled "
        "(neither fallen nor at rest at the maximum time) | fell | diverged | error",
        nullable=False,
        choices=STATUSES,
    ),
    Column(
        "stop_reason",
        "string",
        "-",
        "why the trial stopped: at_rest | fall | divergence | max_time | not_settled (no rest "
        "from the keyframe within settle_max: status error) | exception",
        nullable=False,
        choices=STOP_REASONS,
    ),
    Column("message", "string", "-", "error or divergence message (empty otherwise)"),
    Column("recovered", "boolean", "-", "status is recovered (empty for error rows)"),
    Column(
        "settle_time_s",
        "float64",
        "s",
        "simulated time the robot took to come to rest from the keyframe (the trial clock "
        "starts there)",
    ),
    Column(
        "rest_time_s",
        "float64",
        "s",
        f"time on the trial clock from which the rest condition held until the stop ({REST}; "
        "NaN: not recovered)",
    ),
    Column("fell", "boolean", "-", "the robot fell (see fall_rule)"),
    Column(
        "fall_rule",
        "string",
        "-",
        "rule that declared the fall: 'pelvis_height<Z m' or 'contact:<geom>' (empty: none)",
    ),
    Column("fall_time_s", "float64", "s", "time of the fall (NaN: no fall)"),
    Column("n_steps", "Int64", "-", "number of steps taken (touchdowns)"),
    Column("stepped", "boolean", "-", "at least one step was taken"),
    Column(
        "recovery_time_s",
        "float64",
        "s",
        "rest_time_s - push_start_s: time after the push start from which the COM stayed at "
        "rest (NaN: not recovered)",
    ),
    Column(
        "max_com_excursion_m",
        "float64",
        "m",
        "largest horizontal distance of the COM from its position at the push start",
    ),
    Column(
        "final_com_offset_m",
        "float64",
        "m",
        "horizontal distance of the final COM from the centroid of the final support polygon",
    ),
    Column("final_com_speed_mps", "float64", "m/s", "horizontal COM speed at the end"),
    Column(
        "peak_torque_ratio",
        "float64",
        "-",
        "largest |commanded torque| / torque limit over actuators and ticks",
    ),
    Column("qp_relaxed", "Int64", "-", "control ticks whose QP needed the relaxed fallback"),
    Column("qp_held", "Int64", "-", "control ticks that held the previous torques (QP failed)"),
    Column(
        "sim_time_s",
        "float64",
        "s",
        "time reached on the trial clock (< duration_s when stopped early: at rest or fallen)",
    ),
    Column(
        "wall_time_s", "float64", "s", "wall time of the trial (the only non-reproducible column)"
    ),
    Column(
        "ref_kind",
        "string",
        "-",
        "reference of the prediction errors: step (where the first step landed) | rest "
        "(where the COM came to rest, no step) | none",
        choices=("step", "rest", "none"),
    ),
    Column("ref_x", "float64", "m", "reference location x (landed sole centre or COM at rest)"),
    Column("ref_y", "float64", "m", "reference location y"),
)
#: Columns added after tables were first written, with the value that meant "not in use" then:
#: a table without them reads as one with these values (no sensing, no second push, level floor).
LATER_COLUMNS: dict[str, Any] = {
    **{c.name: "" for c in BASE_COLUMNS if c.name.startswith("push2_") and c.dtype == "string"},
    **{c.name: np.nan for c in BASE_COLUMNS if c.name.startswith("push2_") and c.dtype != "string"},
    **{c.name: 0.0 for c in BASE_COLUMNS if c.name.startswith("state_")},
    "slope_deg": 0.0,  # trials before slopes ran on a level floor
    "slope_direction_deg": 0.0,
}


def columns(names: list[str] | tuple[str, ...] | None = None) -> tuple[Column, ...]:
    """The table's columns for the estimators ``names`` (default: the registered ones)."""
    ests = estimators.available() if names is None else names
    return BASE_COLUMNS + tuple(c for e in ests for c in estimator_columns(e))


def estimators_in(cols: Any) -> list[str]:
    """Estimator names whose column group appears in ``cols`` (in column order)."""
    tag = "_" + ESTIMATOR_SUFFIXES[0]
    return [str(c)[: -len(tag)] for c in cols if str(c).endswith(tag)]


#: The columns with the registered estimators (for documentation: ``bench schema``).
COLUMNS: tuple[Column, ...] = columns()


def names(ests: list[str] | None = None) -> list[str]:
    """Column names in table order, for the estimators ``ests`` (default: the registered)."""
    return [c.name for c in columns(ests)]


def markdown() -> str:
    """Render the schema as a Markdown table (the docs are generated from :data:`COLUMNS`)."""
    lines = ["| column | dtype | unit | description |", "|---|---|---|---|"]
    for c in columns():
        desc = c.description + ("" if c.nullable else " (never empty)")
        lines.append(f"| `{c.name}` | {c.dtype} | {c.unit} | {desc} |")
    return "\n".join(lines) + "\n"


def _kind(dtype: str) -> str:
    return {"boolean": "boolean", "Int64": "integer", "float64": "float", "string": "string"}[dtype]


def _coerce(col: Column, s: pd.Series) -> pd.Series:
    """Convert ``s`` to the column's dtype or raise the qpbenchmark-style message."""
    kind = _kind(col.dtype)
    bad = ResultsSchemaError(f'"{col.name}" column has some non-{kind} values')
    if col.dtype == "boolean":
        if pd.api.types.is_bool_dtype(s.dtype):
            return s.astype("boolean")
        mapping = {
            True: True,
            False: False,
            "True": True,
            "False": False,
            "true": True,
            "false": False,
        }
        vals = []
        for v in s.tolist():
            if v is None or v is pd.NA or (isinstance(v, float) and np.isnan(v)):
                vals.append(pd.NA)
            elif isinstance(v, bool | np.bool_ | str | int) and v in mapping:
                vals.append(mapping[v])
            else:
                raise bad
        return pd.Series(vals, index=s.index, dtype="boolean")
    if col.dtype == "Int64":
        if pd.api.types.is_bool_dtype(s.dtype):
            raise bad
        num = pd.to_numeric(s, errors="coerce")
        if (num.isna() & s.notna()).any():
            raise bad
        finite = num.dropna()
        if (finite != np.round(finite)).any():
            raise bad
        return num.astype("Int64")
    if col.dtype == "float64":
        if pd.api.types.is_bool_dtype(s.dtype):
            raise bad
        num = pd.to_numeric(s, errors="coerce")
        if (num.isna() & s.notna()).any():
            raise bad
        return num.astype("float64")
    # string
    if s.notna().any() and not all(isinstance(v, str) for v in s.dropna().tolist()):
        raise bad
    out = s.astype("string")
    return out


def validate(df: pd.DataFrame) -> pd.DataFrame:
    """Check ``df`` against :data:`COLUMNS` and return it with the schema's dtypes and order.

    Raises:
        ResultsSchemaError: a missing or unknown column, a value of the wrong type, a missing
            value in a non-nullable column, a categorical value outside its choices, or a
            duplicated ``trial_id``.

    """
    cols = columns(estimators_in(df.columns))
    by_name = {c.name for c in cols}
    later = {k: v for k, v in LATER_COLUMNS.items() if k not in df.columns}
    if later:  # a table written before these columns existed: they were not in use
        df = df.assign(**{k: [v] * len(df) for k, v in later.items()})
    missing = [c.name for c in cols if c.name not in df.columns]
    if missing:
        raise ResultsSchemaError(f"results table is missing columns: {', '.join(missing)}")
    extra = [c for c in df.columns if c not in by_name]
    if extra:
        raise ResultsSchemaError(f"results table has unknown columns: {', '.join(map(str, extra))}")
    out = {}
    for col in cols:
        s = _coerce(col, df[col.name])
        if not col.nullable and s.isna().any():
            raise ResultsSchemaError(f'"{col.name}" column has some missing values')
        if col.choices is not None:
            bad = sorted(set(s.dropna().tolist()) - set(col.choices))
            if bad:
                raise ResultsSchemaError(
                    f'"{col.name}" column has values outside {list(col.choices)}: {bad}'
                )
        out[col.name] = s
    res = pd.DataFrame(out, index=df.index)
    dup = res["trial_id"].duplicated()
    if dup.any():
        raise ResultsSchemaError(
            f'"trial_id" column has duplicated values: {sorted(res["trial_id"][dup].unique())[:5]}'
        )
    return res


def to_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Rows (dicts keyed by column name) to a validated DataFrame sorted by ``index``."""
    keys: dict[str, None] = {}
    rows = [{**LATER_COLUMNS, **r} for r in rows]  # rows written before those columns
    for r in rows:
        keys.update(dict.fromkeys(r))
    ests = estimators_in(keys) if rows else None
    cols = columns(ests)
    df = (
        pd.DataFrame(rows, columns=[c.name for c in cols])
        if rows
        else pd.DataFrame({c.name: pd.Series([], dtype=c.dtype) for c in cols})
    )
    df = validate(df)
    return df.sort_values("index", kind="stable").reset_index(drop=True)


def write_table(df: pd.DataFrame, path: Path | str, fmt: str = "parquet") -> Path:
    """Validate and write ``df`` to ``path`` (``.parquet`` or ``.csv``) atomically."""
    if fmt not in FORMATS:
        raise ConfigError(f"format: unknown value {fmt!r}; valid options: {', '.join(FORMATS)}")
    df = validate(df)
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    if fmt == "parquet":
        df.to_parquet(tmp, index=False)
    else:
        df.to_csv(tmp, index=False)
    tmp.replace(path)
    return path


def read_table(path: Path | str) -> pd.DataFrame:
    """Read a results table (parquet or csv, by suffix) and validate it.

    Raises:
        ResultsSchemaError: when the table does not match the schema.
        ConfigError: when the file is missing or of an unknown format.

    """
    path = Path(path)
    if path.is_dir():
        for name in ("trials.parquet", "trials.csv"):
            if (path / name).is_file():
                path = path / name
                break
        else:
            raise ConfigError(f"results: no trials.parquet or trials.csv in {str(path)!r}")
    if not path.is_file():
        raise ConfigError(f"results: no such file {str(path)!r}")
    if path.suffix == ".parquet":
        df = pd.read_parquet(path)
    elif path.suffix == ".csv":
        dtypes = {
            c.name: ("string" if c.dtype == "string" else "object")
            for c in COLUMNS
            if c.dtype in ("string", "boolean")
        }
        df = pd.read_csv(path, dtype=dtypes, keep_default_na=True)
        for c in COLUMNS:  # CSV has no empty string vs missing distinction: restore ""
            if c.dtype == "string" and c.nullable and c.name in df:
                df[c.name] = df[c.name].fillna("")
    else:
        raise ConfigError(f"results: unknown format {path.suffix!r}; valid options: .parquet, .csv")
    return validate(df)
