r"""Planar foot placement estimator (Wight, Kubica, Wang 2008): the core the 3D FPE calls.

Model: a rigid body (mass m, planar inertia J about its COM C) on a massless rigid leg. The
swing foot lands at F, a plastic impact conserves the angular momentum about F, and the body must
then come to rest upright over F. With phi the leg angle from the vertical at impact, the FPE
equation of ``shared/reference/estimators.md`` is

.. math::

    f(\phi) = \frac{(J w_n \cos^2\phi + m h \cos\phi (v_u \cos\phi + v_k \sin\phi))^2}
                    {J \cos^2\phi + m h^2} + 2 m g h \cos\phi (\cos\phi - 1) = 0

and the foot lies at ``F = G + h tan(phi) u``.

Implementation: the root is found in ``t = tan(phi)`` (the step length over the COM height),
where the equation divided by ``2 m cos^2 phi`` reads

.. math::

    \tilde f(t) = \frac{(b + h v_k t)^2}{j + h^2 (1 + t^2)} - \frac{2 g h t^2}{1 + \sqrt{1+t^2}},
    \quad j = J/m, \; b = j w_n + h v_u,

(twice the post-impact kinetic energy plus the potential-energy deficit, per unit mass): the same
sign as f on [0, pi/2), no cancellation at small t, and the root is an ordinary number instead of
an angle crowding pi/2. ``tilde f(0) >= 0`` and ``tilde f(t) -> -inf``, so a root with t >= 0
always exists. It is bracketed by an expanding search from the small-angle estimate, then
polished by Newton's method safeguarded by bisection, all on Python floats (a few microseconds).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ._pendulum import safeguarded_newton

__all__ = [
    "PlanarFPE",
    "fpe_cubic_coefficients",
    "fpe_residual",
    "fpe_slope_residual",
    "solve_planar_fpe",
    "solve_planar_fpe_slope",
]

_T_MAX = 1e8  # tan(phi) beyond which no root is accepted (phi within 1e-8 rad of pi/2)


class PlanarFPE(NamedTuple):
    """Solution of the planar FPE equation.

    Attributes:
        phi: Leg angle from the vertical at impact in [rad], in [0, pi/2).
        tan_phi: tan(phi) [-]; the step is ``h * tan_phi`` along u.
        step: Horizontal distance from G to the foot F in [m] (``h tan phi``).
        leg_length: Leg length at impact ``h / cos(phi)`` in [m].
        residual: Scaled residual ``tilde f(t)`` at the answer in [m^2/s^2].
        iterations: Function evaluations used (bracketing and iteration).
        valid: False when no root was found (then ``reason`` says why).
        reason: Empty when valid.

    """

    phi: float
    tan_phi: float
    step: float
    leg_length: float
    residual: float
    iterations: int
    valid: bool
    reason: str


def fpe_residual(
    phi: float,
    mass: float,
    inertia: float,
    height: float,
    v_u: float,
    v_k: float,
    w_n: float,
    gravity: float,
) -> float:
    """Evaluate the FPE function f(phi) exactly as written in the reference (checks, plots).

    Args:
        phi: Leg angle from the vertical at impact in [rad].
        mass: Body mass m in [kg].
        inertia: Planar inertia J about the COM in [kg m^2].
        height: COM height h above the ground in [m].
        v_u: Horizontal COM velocity toward the fall in [m/s].
        v_k: Vertical COM velocity in [m/s].
        w_n: Angular velocity about the plane normal in [rad/s].
        gravity: Gravity magnitude g in [m/s^2].

    Returns:
        f(phi) in [kg^2 m^4/s^2 / (kg m^2)] = [kg m^2/s^2]: 2 cos^2(phi) times the energy margin.

    """
    c, s = math.cos(phi), math.sin(phi)
    m, h = mass, height
    num = inertia * w_n * c * c + m * h * c * (v_u * c + v_k * s)
    return num * num / (inertia * c * c + m * h * h) + 2.0 * m * gravity * h * c * (c - 1.0)


def fpe_cubic_coefficients(
    mass: float, inertia: float, height: float, v_u: float, w_n: float, gravity: float
) -> tuple[float, float, float, float]:
    """Coefficients of the closed-form cubic in ``c = cos(phi)`` for ``v_k = 0``.

    ``(B^2 + 2 m g h J) c^3 - 2 m g h J c^2 + 2 m^2 g h^3 c - 2 m^2 g h^3 = 0`` with
    ``B = J w_n + m h v_u``.

    Args:
        mass: Body mass m in [kg].
        inertia: Planar inertia J about the COM in [kg m^2].
        height: COM height h in [m].
        v_u: Horizontal COM velocity toward the fall in [m/s].
        w_n: Angular velocity about the plane normal in [rad/s].
        gravity: Gravity magnitude g in [m/s^2].

    Returns:
        (a3, a2, a1, a0), highest power first (the order ``numpy.roots`` takes).

    """
    m, j, h, g = mass, inertia, height, gravity
    b = j * w_n + m * h * v_u
    mgh = m * g * h
    return (b * b + 2 * mgh * j, -2 * mgh * j, 2 * m * mgh * h * h, -2 * m * mgh * h * h)


def solve_planar_fpe(
    mass: float,
    inertia: float,
    height: float,
    v_u: float,
    v_k: float,
    w_n: float,
    gravity: float,
    *,
    xtol: float = 1e-14,
    max_iter: int = 60,
) -> PlanarFPE:
    """Solve the planar FPE equation for the leg angle phi >= 0.

    The root returned is the first sign change of f on [0, pi/2) met by the bracketing search
    (the unique root whenever ``v_k = 0`` and ``J < 3 m h^2``, which covers every humanoid). The
    step direction u must be chosen so that ``b = J w_n / m + h v_u >= 0`` (the body rotates
    toward u); the 3D FPE does so.

    Args:
        mass: Body mass m in [kg], > 0.
        inertia: Planar inertia J about the COM in [kg m^2], >= 0 (0: point mass).
        height: COM height h above the ground in [m], > 0.
        v_u: Horizontal COM velocity toward the fall in [m/s].
        v_k: Vertical COM velocity in [m/s] (up positive).
        w_n: Angular velocity about the plane normal n = k x u in [rad/s].
        gravity: Gravity magnitude g in [m/s^2], > 0.
        xtol: Absolute tolerance on tan(phi) [-].
        max_iter: Largest number of Newton/bisection iterations after bracketing.

    Returns:
        The :class:`PlanarFPE` solution; ``valid`` False (with the last iterate and a
        ``reason``) when no root could be bracketed below phi = pi/2 - 1e-8 or the iteration
        did not converge.

    """
    j = inertia / mass
    h = height
    g = gravity
    b = j * w_n + h * v_u
    hh = h * h
    hvk = h * v_k
    tgh = 2.0 * g * h
    jh = j + hh
    f0 = b * b / jh
    if f0 <= 0.0:  # no momentum about G: the foot goes under the COM
        return PlanarFPE(0.0, 0.0, 0.0, h, 0.0, 0, True, "")

    # Small-angle estimate: f ~ f0 + beta t - alpha t^2 (second order in t).
    alpha = g * h + (f0 * hh - hvk * hvk) / jh
    beta = 2.0 * b * hvk / jh
    if alpha > 0.0:
        t = (beta + math.sqrt(beta * beta + 4.0 * alpha * f0)) / (2.0 * alpha)
    else:  # f grows at first (fast rise, v_k > 0): the root is far from 0, start at 45 deg
        t = 1.0
    lo, hi, flo = 0.0, -1.0, f0
    n_eval = 0
    # Bracket: expand from the estimate until f < 0 (lo keeps the last f >= 0).
    while True:
        s1 = math.sqrt(1.0 + t * t)
        num = b + hvk * t
        f = num * num / (jh + hh * t * t) - tgh * t * t / (1.0 + s1)
        n_eval += 1
        if f < 0.0:
            hi = t
            break
        lo, flo = t, f
        if t > _T_MAX:
            return PlanarFPE(
                math.atan(t), t, h * t, h * s1, f, n_eval, False,
                f"no FPE root below phi = pi/2 (f > 0 up to tan(phi) = {t:.3g})",
            )
        t *= 2.0
    # Safeguarded Newton on [lo, hi] (f(lo) >= 0 > f(hi)), from the end with the smaller |f|.
    if flo < -f and lo > 0.0:
        x, fx = lo, flo
    else:
        x, fx = hi, f
    # s1, num and d of the current x carry over from the evaluation of f to that of f'
    s1 = math.sqrt(1.0 + x * x)
    num = b + hvk * x
    d = jh + hh * x * x
    for _ in range(max_iter):
        dfx = (2.0 * num * hvk * d - num * num * 2.0 * hh * x) / (d * d) - tgh * x / s1
        xn = x - fx / dfx if dfx != 0.0 else lo - 1.0
        if not lo <= xn <= hi:
            xn = 0.5 * (lo + hi)
        step = abs(xn - x)
        x = xn
        s1 = math.sqrt(1.0 + x * x)
        num = b + hvk * x
        d = jh + hh * x * x
        fx = num * num / d - tgh * x * x / (1.0 + s1)
        n_eval += 1
        if fx < 0.0:
            hi = x
        elif fx > 0.0:
            lo = x
        else:
            break
        tol = xtol * (1.0 + x)
        # stop when this step, the bracket, or the next Newton step (predicted) is below tol
        if step <= tol or hi - lo <= tol or (dfx != 0.0 and abs(fx) <= tol * abs(dfx)):
            break
    else:
        return PlanarFPE(
            math.atan(x), x, h * x, h * s1, fx, n_eval, False,
            f"FPE root not converged in {max_iter} iterations (bracket [{lo:.3g}, {hi:.3g}])",
        )
    return PlanarFPE(math.atan(x), x, h * x, h * s1, fx, n_eval, True, "")


def fpe_slope_residual(
    t: float, j: float, height: float, v_u: float, v_k: float, w_n: float, gravity: float,
    rise: float,
) -> tuple[float, float]:  # fmt: skip
    r"""Scaled FPE residual on an inclined plane, and its derivative, in ``t = d / h``.

    The foot lands on the plane at horizontal distance ``d = h t`` from G along u, where the
    plane rises by ``rise d`` (``rise`` = the plane's slope along u, positive uphill). C is then
    ``h_F = h (1 - rise t)`` above the foot, the leg is ``l = h sqrt(q)``,
    ``q = t^2 + (1 - rise t)^2``, the momentum about the foot is
    ``m (j w_n + h v_u (1 - rise t) + h v_k t)`` and C must rise by ``l - h_F``:

    .. math::

        \tilde f(t) = \frac{(b + h (v_k - \sigma v_u) t)^2}{j + h^2 q}
                      - \frac{2 g h t^2}{\sqrt{q} + 1 - \sigma t},
        \quad b = j w_n + h v_u,

    (``l - h_F = h t^2 / (sqrt(q) + 1 - rise t)``, no cancellation). With ``rise = 0`` it is
    the flat-ground residual of :func:`solve_planar_fpe`.

    Args:
        t: Step over vertical COM height, ``d / h`` [-], with ``1 - rise t > 0``.
        j: ``J / m`` [m^2].
        height: Vertical COM height h above the plane at G [m].
        v_u: Horizontal COM velocity along u [m/s].
        v_k: Vertical COM velocity [m/s].
        w_n: Angular velocity about n [rad/s].
        gravity: g [m/s^2].
        rise: Slope of the plane along u [-].

    Returns:
        ``(f, df/dt)`` in [m^2/s^2].

    """
    h, g, sg = height, gravity, rise
    b = j * w_n + h * v_u
    kap = h * (v_k - sg * v_u)
    w = 1.0 - sg * t
    q = t * t + w * w
    dq = 2.0 * t - 2.0 * sg * w
    num = b + kap * t
    den = j + h * h * q
    sq = math.sqrt(q)
    den2 = sq + w
    dden2 = 0.5 * dq / sq - sg
    f = num * num / den - 2.0 * g * h * t * t / den2
    df = (2.0 * num * kap * den - num * num * h * h * dq) / (den * den) - 2.0 * g * h * (
        2.0 * t * den2 - t * t * dden2
    ) / (den2 * den2)
    return f, df


def solve_planar_fpe_slope(
    mass: float, inertia: float, height: float, v_u: float, v_k: float, w_n: float,
    gravity: float, rise: float, *, xtol: float = 1e-14, max_iter: int = 100,
) -> PlanarFPE:  # fmt: skip
    """Solve the planar FPE with the foot landing on an inclined plane (3D FPE on a slope).

    Assumption (stated for the 3D FPE on a slope): the swing foot lands *on the plane* along
    the horizontal step direction u, i.e. in the vertical FPE plane through G, where the
    plane's section is a line of slope ``rise``; everything else is the flat FPE (instant foot
    placement, plastic impact about the foot, rest upright over it). ``rise == 0`` calls
    :func:`solve_planar_fpe` (the flat answer, to the last bit).

    The root is the first sign change of :func:`fpe_slope_residual` in ``t >= 0``: the
    residual is ``>= 0`` at t = 0; downhill and on the level it tends to -inf, so a root
    exists; uphill the foot cannot land above C (``t < 1 / rise``) and the search stops
    there, ``valid`` False when the residual is still positive (the step needed would meet the
    slope at or above the COM's height).

    Args:
        mass: m [kg], > 0.
        inertia: Planar inertia J about C [kg m^2], >= 0.
        height: Vertical COM height h above the plane at G [m], > 0.
        v_u: Horizontal COM velocity toward the fall [m/s].
        v_k: Vertical COM velocity [m/s].
        w_n: Angular velocity about n = k x u [rad/s].
        gravity: g [m/s^2].
        rise: Slope of the plane along u [-] (positive uphill).
        xtol: Tolerance on t [-].
        max_iter: Iteration cap after bracketing.

    Returns:
        :class:`PlanarFPE` with ``phi`` the leg angle from vertical at impact
        (``atan2(t, 1 - rise t)``), ``tan_phi`` = t (step over height, not tan(phi) on a
        slope), ``step`` = h t the horizontal distance G -> F, ``leg_length`` = h sqrt(q).

    """
    if rise == 0.0:
        return solve_planar_fpe(mass, inertia, height, v_u, v_k, w_n, gravity, xtol=xtol)
    j = inertia / mass
    h = height

    def fun(t: float) -> tuple[float, float]:
        return fpe_slope_residual(t, j, h, v_u, v_k, w_n, gravity, rise)

    def answer(t: float, f: float, n: int, valid: bool, reason: str) -> PlanarFPE:
        w = 1.0 - rise * t
        return PlanarFPE(
            math.atan2(t, w), t, h * t, h * math.sqrt(t * t + w * w), f, n, valid, reason
        )

    f0 = fun(0.0)[0]
    if f0 <= 0.0:
        return answer(0.0, 0.0, 1, True, "")
    t_cap = 1.0 / rise if rise > 0.0 else _T_MAX
    # Bracket: expand from 0.25 until f < 0 or the cap (the foot at C's height uphill).
    lo, flo, t, n = 0.0, f0, 0.25, 1
    while True:
        if t >= t_cap:
            t = t_cap * (1.0 - 1e-12) if rise > 0.0 else t_cap
        f = fun(t)[0]
        n += 1
        if f < 0.0:
            break
        lo, flo = t, f
        if t >= t_cap * (1.0 - 1e-12):
            reason = (
                f"no FPE root on the slope (rise {rise:.3g}): the residual is still positive "
                "where the plane reaches the COM's height"
                if rise > 0.0
                else f"no FPE root below phi = pi/2 (f > 0 up to t = {t:.3g})"
            )
            return answer(t, f, n, False, reason)
        t *= 2.0
    x, its = safeguarded_newton(fun, lo, t, flo, f, xtol, max_iter)
    return answer(x, fun(x)[0], n + its, True, "")
