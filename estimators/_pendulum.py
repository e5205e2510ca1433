r"""Rimless-wheel pendulum helpers shared by the SFPE and the GFPE (scalar ``math``, no numpy).

Everything here is dimensionless: energies are divided by ``m g l`` (the peak potential energy
of C above the anchor), so that with

* ``e0 = E0 / (m g l)``                         current energy,
* ``tc = T_C / (m g l)``                        vertical-axis energy at the top (eq. 5),
* ``p  = m l^2 / I^omega``, in (0, 1]          impact-plane inertia ratio (eq. 15),
* ``qg = m l^2 / I_C^gamma``                   horizontal-plane inertia ratio (eta of eq. 5),

the SFPE equation (14) on flat ground (``theta- = theta+ = alpha``) reads

.. math::

    f(\alpha) = (1 - \cos\alpha) + \psi^2 t_c (1 - 1/\eta)
                 - \zeta^2 (e_0 - t_c/\eta - \cos\alpha) = 0,

with ``eta = 1 + qg sin^2(alpha)``, ``psi = (1 - qg sin^2 alpha) / (1 + qg sin^2 alpha)`` and
``zeta = 1 - 2 p sin^2(alpha)`` (eqs. 5, 8, 10, 15). ``f`` is "energy needed to come to rest
above the new foot" minus "energy left after the impact": ``f < 0`` means the model falls on
forward over the new foot (step too short), ``f > 0`` that it falls back (step too long).
The GFPE is the special case ``p = 1`` (``I_C = 0``, ``zeta = cos 2 alpha``) and ``tc = 0``.

The roots are found by a safeguarded Newton iteration inside a sign-change bracket (every
Newton step that leaves the bracket or does not halve it is replaced by bisection), which
costs a handful of evaluations instead of the ~40 of plain bisection or a scipy call.
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = [
    "QUARTER_PI",
    "eq14",
    "eq14_slope",
    "eq14_x",
    "no_step_distance",
    "safeguarded_newton",
    "segment_point",
    "solve_alpha",
    "step_branch",
    "step_branch_slope",
    "turn_back_angle",
]

QUARTER_PI = 0.25 * math.pi
_TINY = 1e-12  # [m]


def no_step_distance(l2: float, e0: float, mg: float) -> float:
    """Closest horizontal approach ``d_min`` [m] of C to the anchor when no step is needed.

    With the CMP held at the anchor, C comes to rest at the leg length ``l* = E0 / (m g)``
    (convention 6), i.e. at ``d_min = sqrt(l^2 - l*^2)`` from the anchor.

    Args:
        l2: Squared leg length ``l^2`` [m^2] (anchor to C).
        e0: Energy ``E0`` [J] of the pendulum about the anchor.
        mg: Weight ``m g`` [N].

    Returns:
        ``d_min`` [m], >= 0.

    """
    l_star = e0 / mg
    return math.sqrt(max(l2 - l_star * l_star, 0.0))


def segment_point(
    ax: float, ay: float, rx: float, ry: float, rho: float, dist: float
) -> tuple[float, float]:
    """Point at ``dist`` [m] from the anchor A on the horizontal segment A -> G.

    Args:
        ax: Anchor x [m].
        ay: Anchor y [m].
        rx: ``G_x - A_x`` [m].
        ry: ``G_y - A_y`` [m].
        rho: ``|G - A|`` [m] (horizontal).
        dist: Distance from A [m]; clipped to ``rho`` (the point is at most G).

    Returns:
        ``(x, y)`` [m]; A itself when G is on A.

    """
    if rho > _TINY:
        t = min(dist / rho, 1.0)
        return ax + t * rx, ay + t * ry
    return ax, ay


def eq14_x(x: float, e0: float, tc: float, p: float, qg: float) -> tuple[float, float]:
    """Residual of eq. (14) as a function of ``x = sin^2(alpha)``, and ``df/dx``.

    In ``x`` the residual is close to linear (``f'(alpha)`` vanishes at 0 like ``sin alpha``),
    so Newton needs about 4 evaluations, and it costs one ``sqrt`` and no trigonometry.

    Args:
        x: ``sin^2(alpha)`` in [0, 1/2] (alpha in [0, pi/4]).
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``.
        p: ``m l^2 / I^omega``.
        qg: ``m l^2 / I_C^gamma`` (ignored when ``tc == 0``).

    Returns:
        ``(f, df/dx)`` in units of m g l.

    """
    c = math.sqrt(1.0 - x)
    zeta = 1.0 - 2.0 * p * x
    omc = x / (1.0 + c)  # 1 - cos(alpha), exact near 0
    h2c = 0.5 / c  # d(1 - cos)/dx
    if tc == 0.0:
        b = e0 - c
        return omc - zeta * zeta * b, h2c + 4.0 * p * zeta * b - zeta * zeta * h2c
    inv = 1.0 / (1.0 + qg * x)  # 1 / eta
    dinv = -qg * inv * inv
    psi = 2.0 * inv - 1.0
    w = tc * (1.0 - inv)
    top = psi * psi * w  # psi^2 T_C (1 - 1/eta)
    dtop = 4.0 * psi * dinv * w - psi * psi * tc * dinv
    b = e0 - tc * inv - c  # T^omega_- / (m g l), eq. (6)
    db = h2c - tc * dinv
    return omc + top - zeta * zeta * b, h2c + dtop + 4.0 * p * zeta * b - zeta * zeta * db


def eq14(a: float, e0: float, tc: float, p: float, qg: float) -> tuple[float, float]:
    """Dimensionless residual ``f(alpha)`` of eq. (14) and its derivative ``df/dalpha``.

    Args:
        a: Half leg separation alpha in [rad], in [0, pi/2).
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``.
        p: ``m l^2 / I^omega``.
        qg: ``m l^2 / I_C^gamma`` (ignored when ``tc == 0``).

    Returns:
        ``(f, f')``: residual (units of m g l) and its derivative in [1/rad].

    """
    s = math.sin(a)
    f, dfx = eq14_x(s * s, e0, tc, p, qg)
    return f, dfx * 2.0 * s * math.cos(a)


def safeguarded_newton(
    fun: Callable[[float], tuple[float, float]],
    lo: float,
    hi: float,
    f_lo: float,
    f_hi: float,
    xtol: float = 1e-14,
    maxiter: int = 100,
    x0: float | None = None,
) -> tuple[float, int]:
    """Root of ``fun`` in ``[lo, hi]`` given a sign change ``f_lo * f_hi <= 0``.

    Args:
        fun: ``x -> (f(x), f'(x))``.
        lo: Lower end of the bracket.
        hi: Upper end of the bracket.
        f_lo: ``f(lo)``.
        f_hi: ``f(hi)``.
        xtol: Absolute tolerance on x.
        maxiter: Iteration cap (bisection alone needs ~50 for [0, pi/4] to 1e-14).
        x0: First iterate; the regula-falsi point of the bracket when None or outside it.

    Returns:
        ``(root, iterations)``.

    """
    if f_lo == 0.0:
        return lo, 0
    if f_hi == 0.0:
        return hi, 0
    neg_lo = f_lo < 0.0
    x = math.nan if x0 is None else x0
    if not lo < x < hi:
        x = lo + (hi - lo) * f_lo / (f_lo - f_hi)  # regula falsi
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
    dx_old = dx = hi - lo
    for it in range(1, maxiter + 1):
        f, df = fun(x)
        if f == 0.0:
            return x, it
        if (f < 0.0) == neg_lo:
            lo = x
        else:
            hi = x
        if df != 0.0:
            step = f / df
            if abs(step) < xtol:
                return x - step, it
            x_new = x - step
        else:
            x_new = math.nan
        # Bisect when Newton leaves the bracket or does not at least halve the step (rtsafe).
        if not lo < x_new < hi or abs(2.0 * f) > abs(dx_old * df):
            dx_old = dx
            dx = 0.5 * (hi - lo)
            x = lo + dx
        else:
            dx_old = dx
            dx = x - x_new
            x = x_new
        if abs(dx) < xtol or hi - lo < xtol:
            return x, it
    return x, maxiter


def solve_alpha(
    e0: float, tc: float, p: float, qg: float, lo: float, f_lo: float
) -> tuple[float | None, int]:
    """Root of eq. (14) in ``x = sin^2(alpha)`` on ``[lo, 1/2]`` given ``f(lo) = f_lo <= 0``.

    Args:
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``.
        p: ``m l^2 / I^omega``.
        qg: ``m l^2 / I_C^gamma``.
        lo: Lower end of the search, ``sin^2`` of the smallest admissible alpha, in [0, 1/2).
        f_lo: ``f(lo)``, <= 0.

    Returns:
        ``(x, iterations)`` with ``x = sin^2(alpha)``; x is None when ``f(pi/4) < 0`` (no root:
        the step needed is beyond the model's maximum leg separation pi/2).

    """
    f_hi = eq14_x(0.5, e0, tc, p, qg)[0]
    if f_hi < 0.0:
        return None, 0
    # First iterate: root of the Taylor expansion of f about x = 0 to second order,
    # f ~ -eps + 4 p eps x + a2 x^2 with eps = e0 - 1 - tc. When eps is small the root sits
    # where f' ~ 0 and Newton from a linear guess would crawl.
    eps = e0 - 1.0 - tc
    a2 = 2.0 * p + 4.0 * tc * qg * (p - qg) - 4.0 * p * p * eps
    x0 = None
    if a2 > 0.0 and eps > 0.0:
        a1 = 4.0 * p * eps
        x0 = 2.0 * eps / (a1 + math.sqrt(a1 * a1 + 4.0 * a2 * eps))
    hi = 0.5
    if f_lo == 0.0:
        return lo, 0
    if f_hi == 0.0:
        return hi, 0
    # The loop below is safeguarded_newton with eq14_x inlined: this is the estimator's hot
    # path and the call overhead of the generic version is about a third of its cost.
    x = math.nan if x0 is None else x0
    if not lo < x < hi:
        x = lo - (hi - lo) * f_lo / (f_hi - f_lo)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
    dx_old = dx = hi - lo
    two_p = 2.0 * p
    four_p = 4.0 * p
    it = 0
    while it < 100:
        it += 1
        c = math.sqrt(1.0 - x)
        zeta = 1.0 - two_p * x
        zeta2 = zeta * zeta  # the repeated products once (the same floats)
        h2c = 0.5 / c
        if tc == 0.0:
            b = e0 - c
            f = x / (1.0 + c) - zeta2 * b
            df = h2c + four_p * zeta * b - zeta2 * h2c
        else:
            inv = 1.0 / (1.0 + qg * x)
            dinv = -qg * inv * inv
            psi = 2.0 * inv - 1.0
            psi2 = psi * psi
            w = tc * (1.0 - inv)
            b = e0 - tc * inv - c
            f = x / (1.0 + c) + psi2 * w - zeta2 * b
            df = (
                h2c
                + 4.0 * psi * dinv * w
                - psi2 * tc * dinv
                + four_p * zeta * b
                - zeta2 * (h2c - tc * dinv)
            )
        if f == 0.0:
            return x, it
        if f < 0.0:
            lo = x
        else:
            hi = x
        if df != 0.0:
            step = f / df
            if -1e-13 < step < 1e-13:
                return x - step, it
            x_new = x - step
        else:
            x_new = math.nan
        if not lo < x_new < hi or 4.0 * f * f > (dx_old * df) ** 2:
            dx_old = dx
            dx = 0.5 * (hi - lo)
            x = lo + dx
        else:
            dx_old = dx
            dx = x - x_new
            x = x_new
        if -1e-13 < dx < 1e-13 or hi - lo < 1e-13:
            return x, it
    return x, it


def turn_back_angle(e0: float, tc: float, qg: float, theta0: float) -> tuple[float, int]:
    """Angle theta* where omega vanishes when C cannot pass over the anchor (convention 7b).

    Solves ``tc / eta(theta) + cos(theta) = e0`` (i.e. ``k0^2 / (2 I^gamma(theta*)) +
    m g l cos(theta*) = E0``) on ``(0, theta0]``, in ``x = sin^2(theta)``. The left side
    decreases strictly on ``[0, pi/2)``, is ``tc + 1 > e0`` at 0 and ``e0 - T^omega_0/(m g l)
    <= e0`` at theta0, so the root exists and is unique.

    Args:
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``, with ``tc + 1 > e0``.
        qg: ``m l^2 / I_C^gamma``.
        theta0: Current leg angle from vertical in [rad], in (0, pi/2).

    Returns:
        ``(theta_star, iterations)``.

    """

    def h(x: float) -> tuple[float, float]:
        c = math.sqrt(1.0 - x)
        inv = 1.0 / (1.0 + qg * x)
        return tc * inv + c - e0, -tc * qg * inv * inv - 0.5 / c

    s0 = math.sin(theta0)
    x0 = s0 * s0
    h_hi = h(x0)[0]
    if h_hi >= 0.0:  # omega0 == 0: C is turning back right now
        return theta0, 0
    x, it = safeguarded_newton(h, 0.0, x0, tc + 1.0 - e0, h_hi, 1e-13)
    return math.asin(math.sqrt(x)), it


def step_branch(
    e0: float, tc: float, p: float, qg: float, theta0: float, far: bool
) -> tuple[str, float, int]:
    """Decide the stepping branch of the rimless-wheel model once a no-step answer is excluded.

    The model falls about the anchor from theta0 to the impact angle alpha. On the near side
    (C has still to pass over the anchor) alpha is searched in ``(0, pi/4]``; on the far side
    (C is already beyond the anchor along the step direction) the impact lies ahead of the
    current angle, so alpha is searched in ``[theta0, pi/4]``.

    Args:
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``.
        p: ``m l^2 / I^omega``.
        qg: ``m l^2 / I_C^gamma``.
        theta0: Current leg angle from vertical in [rad].
        far: True when C is already beyond the anchor along the step direction.

    Returns:
        ``(branch, angle, iterations)`` with branch one of

        * ``"step"``: angle is the root alpha of eq. (14);
        * ``"turn_back"`` (convention 7b, near side only): angle is theta*;
        * ``"no_root_beyond_leg_separation"``: ``f(pi/4) < 0`` (or theta0 >= pi/4 on the far
          side); angle is pi/4;
        * ``"no_root_step_now"`` (far side only): ``f(theta0) > 0``, every step the model can
          still take makes C fall back over the anchor; angle is theta0 (step now).

    """
    if far:
        if theta0 >= QUARTER_PI:
            return "no_root_beyond_leg_separation", QUARTER_PI, 0
        s0 = math.sin(theta0)
        lo = s0 * s0
        f_lo = eq14_x(lo, e0, tc, p, qg)[0]
    else:
        lo = 0.0
        f_lo = 1.0 + tc - e0  # f(0): psi = eta = zeta = 1
    if f_lo > 0.0:
        if far:
            return "no_root_step_now", theta0, 0
        theta_star, it = turn_back_angle(e0, tc, qg, theta0)
        return "turn_back", theta_star, it
    x, it = solve_alpha(e0, tc, p, qg, lo, f_lo)
    if x is None:
        return "no_root_beyond_leg_separation", QUARTER_PI, it
    return "step", math.asin(math.sqrt(x)), it


def eq14_slope(
    a: float, beta: float, e0: float, tc: float, p: float, qg: float
) -> tuple[float, float]:
    r"""Dimensionless residual of eq. (14) on one inclined plane, and ``df/dalpha``.

    With the impact plane vertical and the ground's section in it a line at angle beta to the
    horizontal (positive when S is uphill of A0), the chord A0 -> S of the rimless wheel makes
    ``theta- = alpha - beta`` (leg A0 -> C from vertical at impact, positive when C is ahead of
    A0) and ``theta+ = alpha + beta`` (C behind S after impact), signed. Then (``d = l sin``,
    signed, in eq. 10)

    .. math::

        f = (1 - \cos\theta_+) + \psi^2 t_c (1 - 1/\eta_+)
            - \zeta^2 (e_0 - t_c/\eta_- - \cos\theta_-),

        \psi = \frac{1 - q_g \sin\theta_+ \sin\theta_-}{1 + q_g \sin^2\theta_-},\quad
        \eta_\pm = 1 + q_g \sin^2\theta_\pm,\quad \zeta = 1 - 2 p \sin^2\alpha,

    ``zeta`` unchanged (the legs still meet at 2 alpha, eq. 7). ``beta = 0`` is :func:`eq14`.

    Args:
        a: alpha [rad].
        beta: The chord's angle above horizontal [rad].
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``.
        p: ``m l^2 / I^omega``.
        qg: ``m l^2 / I_C^gamma`` (ignored when ``tc == 0``).

    Returns:
        ``(f, df/dalpha)`` in units of m g l.

    """
    tp, tm = a + beta, a - beta
    sp_, cp_ = math.sin(tp), math.cos(tp)
    sm, cm = math.sin(tm), math.cos(tm)
    sa = math.sin(a)
    s2a = math.sin(2.0 * a)
    zeta = 1.0 - 2.0 * p * sa * sa
    dzeta = -2.0 * p * s2a
    if tc == 0.0:
        r = e0 - cm
        f = (1.0 - cp_) - zeta * zeta * r
        return f, sp_ - 2.0 * zeta * dzeta * r - zeta * zeta * sm
    eta_p = 1.0 + qg * sp_ * sp_
    eta_m = 1.0 + qg * sm * sm
    deta_p = 2.0 * qg * sp_ * cp_
    deta_m = 2.0 * qg * sm * cm
    num = 1.0 - qg * sp_ * sm
    dnum = -qg * s2a  # d(sin tp sin tm)/da = sin(tp + tm)
    psi = num / eta_m
    dpsi = (dnum * eta_m - num * deta_m) / (eta_m * eta_m)
    w = tc * (1.0 - 1.0 / eta_p)
    dw = tc * deta_p / (eta_p * eta_p)
    r = e0 - tc / eta_m - cm
    dr = tc * deta_m / (eta_m * eta_m) + sm
    f = (1.0 - cp_) + psi * psi * w - zeta * zeta * r
    df = sp_ + 2.0 * psi * dpsi * w + psi * psi * dw - 2.0 * zeta * dzeta * r - zeta * zeta * dr
    return f, df


_SCAN = 16  # sub-intervals of the first-sign-change scan on a slope


def step_branch_slope(
    e0: float, tc: float, p: float, qg: float, theta0: float, far: bool, beta: float
) -> tuple[str, float, int]:
    """:func:`step_branch` on one inclined plane (``beta == 0`` calls it: the flat answer).

    The admissible impact angles: the swing foot must not already be under the plane, so the
    impact lies at or ahead of the current leg angle (signed ``theta_0s = +theta0`` on the far
    side, ``-theta0`` on the near side): ``theta- >= theta_0s``; after the impact C must still
    have to rise to the top over S, ``theta+ >= 0``; and ``alpha >= 0``. Hence
    ``alpha in [max(0, theta_0s + beta, -beta), pi/4]``. Uphill (beta > 0) the impact may come
    before C passes over A0 (``theta- < 0``); downhill the shortest step has ``theta+ = 0``.

    Branches as :func:`step_branch`; ``"turn_back"`` is decided as on flat ground (C cannot
    pass over A0: ``1 + tc - e0 > 0``, near side), ``"no_root_step_now"`` now also on the
    near side uphill when even the earliest step the slope allows (the swing foot touching the
    plane now) makes C fall back; its angle is that earliest alpha. The root is the first sign
    change of :func:`eq14_slope` in a 16-interval scan, polished by safeguarded Newton.

    Args:
        e0: ``E0 / (m g l)``.
        tc: ``T_C / (m g l)``.
        p: ``m l^2 / I^omega``.
        qg: ``m l^2 / I_C^gamma``.
        theta0: Current leg angle from vertical in [rad] (unsigned).
        far: True when C is already beyond the anchor along the step direction.
        beta: The chord's angle above horizontal [rad] (``atan`` of the plane's rise along u).

    Returns:
        ``(branch, angle, iterations)`` as :func:`step_branch`.

    """
    if beta == 0.0:
        return step_branch(e0, tc, p, qg, theta0, far)
    if not far and 1.0 + tc - e0 > 0.0:
        theta_star, it = turn_back_angle(e0, tc, qg, theta0)
        return "turn_back", theta_star, it
    ts0 = theta0 if far else -theta0
    lo = max(0.0, ts0 + beta, -beta)
    if lo >= QUARTER_PI:
        return "no_root_beyond_leg_separation", QUARTER_PI, 0

    def fun(a: float) -> tuple[float, float]:
        return eq14_slope(a, beta, e0, tc, p, qg)

    f_lo = fun(lo)[0]
    if f_lo > 0.0:
        return "no_root_step_now", lo, 1
    a0, f0 = lo, f_lo
    step = (QUARTER_PI - lo) / _SCAN
    for i in range(1, _SCAN + 1):
        a1 = QUARTER_PI if i == _SCAN else lo + i * step
        f1 = fun(a1)[0]
        if f1 >= 0.0:
            root, it = safeguarded_newton(fun, a0, a1, f0, f1, 1e-14)
            return "step", root, it + i + 1
        a0, f0 = a1, f1
    return "no_root_beyond_leg_separation", QUARTER_PI, _SCAN + 1
