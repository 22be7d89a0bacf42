"""Flow regimes from a sweep of the Reynolds number: where Darcy's law stops holding.

The apparent permeability of a force-driven run, k_app = mu U / (rho |f|) (U the superficial
velocity along f), is the intrinsic permeability k while the flow creeps and falls below it
as inertia grows. From points (Re, k_app) this module finds, from the data alone:

- the intrinsic k: the creeping limit, fitted as 1/k_app = 1/k + c Re^2 over the points
  whose k_app lies within ``CREEPING_FIT`` of the lowest-Re value (the weak-inertia law below,
  so that a lowest point already off by a little does not bias k);
- the regime of each point, from the deviation D = k / k_app - 1 and its local exponent
  n = d ln D / d ln Re (central differences in log Re):
  * creeping: |1 - k_app / k| <= ``CREEPING_TOL`` (1%);
  * weak inertia: n >= ``EXPONENT_SPLIT``: D grows as Re^2, the cubic correction of the
    drag (Mei & Auriault 1991, J. Fluid Mech. 222, 647; Firdaouss, Guermond & Le Quere 1997,
    J. Fluid Mech. 343, 331: no Re-linear term in the weak-inertia regime of a spatially
    periodic medium, so the first correction to the force is cubic in U);
  * Forchheimer: n < ``EXPONENT_SPLIT``: D grows as Re, 1/k_app = 1/k_F + beta rho U / mu
    (Forchheimer 1901; the quadratic drag of strong inertia, e.g. Hill, Koch & Ladd 2001,
    J. Fluid Mech. 448, 243, sec. 4);
  * unsteady: the run found no steady state and its history oscillates (periodic or
    chaotic): the time average of k_app over the last half, its fluctuation and the
    dominant frequency with the Strouhal number St = f_dom l / U.
- the weak-inertia coefficient b of k / k_app - 1 = b Re^2 (the drag's cubic correction,
  f = mu U / (rho k) (1 + b Re^2); 1 - k_app / k to leading order), fitted over the
  weak-inertia points and the creeping ones whose deviation is above ``WEAK_FLOOR`` and
  grows as Re^2 already, and the Forchheimer beta (1/m),
  each a least-squares fit with its standard error, the Re range it holds over, and the
  transitions between consecutive regimes (the geometric mean of the last Re of one and the
  first of the next).

The exponent split 1.5 lies half-way between the two laws' exponents 2 and 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

REGIMES = ("creeping", "weak_inertia", "forchheimer", "unsteady")
CREEPING_TOL = 0.01
# points within this of the lowest-Re k_app enter the creeping fit: past a few per cent the
# deviation of an ordered sphere array already grows as Re, not Re^2 (SC at porosity 0.875:
# a 5% window biased k by +0.14%, docs/validation/regimes_lattices.md)
CREEPING_FIT = 0.02
EXPONENT_SPLIT = 1.5
# the smallest deviation k / k_app - 1 a weak-inertia fit takes (100 times the steady
# solver's default tolerance: below it the deviation is the solve's error)
WEAK_FLOOR = 1e-4
# an unsteady history: the last half's velocity fluctuates by more than this fraction of its
# mean (rms about its linear trend), and the trend over that half is smaller than the
# fluctuation (otherwise the run is still settling, not unsteady)
UNSTEADY_FLUCTUATION = 1e-3
# a dominant spectral peak with at least this share of the fluctuation's power: periodic;
# below it: chaotic
PERIODIC_SHARE = 0.5
# an oscillation across the force has saturated where its rms in the last quarter of the
# march lies within this factor of that in the quarter before
SATURATED_GROWTH = 1.25


class RegimeError(ValueError):
    """Points from which no regime map can be made (named in the message)."""


@dataclass
class Point:
    re: float                        # measured Reynolds number (the run's definition)
    k_app: float                     # apparent permeability, m^2
    superficial_velocity: float      # U, m/s
    mode: str = ""                   # creeping, eulerian or dynamic
    converged: bool = True           # the run reached its steady state
    case: str = ""
    history: tuple | None = None     # (times, U) of the run, for the unsteady test
    unsteady: dict | None = field(default=None)   # the run's own time averages, if any
    regime: str = ""
    # sigma l / U of the run's stability test (run.stability_periods) and its verdict, None
    # where not tested
    growth_rate: float | None = None
    stable: bool | None = None


def unsteady_signature(times, velocity) -> dict | None:
    """The last half of a velocity history (times in s, U in m/s), or None where it is steady
    or still settling: the mean, the relative fluctuation (rms about the linear trend over the
    mean), the dominant frequency (Hz, the largest peak of the periodogram on a uniform
    resampling) and whether that peak carries most of the fluctuation (periodic) or not
    (chaotic)."""
    t = np.asarray(times, float)
    u = np.asarray(velocity, float)
    if t.size < 16:
        return None
    keep = t >= t[0] + 0.5 * (t[-1] - t[0])
    t, u = t[keep], u[keep]
    if t.size < 8 or t[-1] <= t[0]:
        return None
    mean = float(np.mean(u))
    if mean == 0.0:
        return None
    slope, icpt = np.polyfit(t - t[0], u, 1)
    resid = u - (icpt + slope * (t - t[0]))
    rms = float(np.sqrt(np.mean(resid ** 2)))
    drift = abs(slope) * (t[-1] - t[0])
    if rms < UNSTEADY_FLUCTUATION * abs(mean) or drift > rms:
        return None
    tu = np.linspace(t[0], t[-1], t.size)
    freq, power = _periodogram(np.interp(tu, t, resid), float(tu[1] - tu[0]))
    i = int(np.argmax(power))
    share = float((power[max(i - 1, 0):i + 2].sum()) / power.sum()) if power.sum() > 0 else 0.0
    return {"mean_velocity": mean, "fluctuation": rms / abs(mean),
            "frequency": float(freq[i]), "kind": "periodic" if share >= PERIODIC_SHARE
            else "chaotic", "peak_share": share}


def dominant_frequency(times, values):
    """The largest periodogram peak (Hz) of the last half of a series (its linear trend
    removed, Hann window, uniform resampling), and the series' rms about that trend."""
    f, rms, _, _ = _tone(times, values)
    return f, rms


def _tone(times, values):
    """:func:`dominant_frequency` of the last half of a series, with the share of the
    fluctuation's power in its peak (three bins) and the ratio of the rms about the trend in
    the last quarter of the series to that in the quarter before (an oscillation still
    growing or decaying: far from 1): (f, rms, share, growth), (None, 0, 0, nan) from too few
    records."""
    t, u = np.asarray(times, float), np.asarray(values, float)
    keep = t >= t[0] + 0.5 * (t[-1] - t[0]) if t.size else t.astype(bool)
    t, u = t[keep], u[keep]
    if t.size < 8 or t[-1] <= t[0]:
        return None, 0.0, 0.0, float("nan")
    tu = np.linspace(t[0], t[-1], t.size)
    r = np.interp(tu, t, u)
    r = r - np.polyval(np.polyfit(tu - tu[0], r, 1), tu - tu[0])
    freq, power = _periodogram(r, float(tu[1] - tu[0]))
    i = int(np.argmax(power))
    share = float(power[max(i - 1, 0):i + 2].sum() / power.sum()) if power.sum() > 0 else 0.0
    h = r.size // 2
    a, b = float(np.sqrt(np.mean(r[:h] ** 2))), float(np.sqrt(np.mean(r[h:] ** 2)))
    return float(freq[i]), float(np.sqrt(np.mean(r * r))), share, \
        (b / a if a > 0 else float("inf"))


def _periodogram(r, dt):
    """(frequencies in Hz, power) of a uniformly sampled series r with step dt, Hann
    window, the zero frequency's power set to zero."""
    power = np.abs(np.fft.rfft(r * np.hanning(r.size))) ** 2
    power[0] = 0.0
    return np.fft.rfftfreq(r.size, d=dt), power


def unsteady_summary(history, length, direction=None):
    """Time averages of an unsteady march's last half, or None where the last half is steady
    or still settling. The march is unsteady where U, the superficial velocity along the
    force, fluctuates (:func:`unsteady_signature`), or, where the records carry the
    superficial velocity vector (``U_vector``) and the force's unit ``direction`` is given,
    where its part across the force oscillates by more than ``UNSTEADY_FLUCTUATION`` of |<U>|
    with an amplitude that has saturated (its rms in the last quarter within
    ``SATURATED_GROWTH`` of that in the quarter before): a shedding mode just past its onset
    moves U at second order only, at twice its frequency, and mostly across the force. Then
    the mean vector, and the dominant frequency of the transverse part where that fluctuates
    more than U does; the Strouhal number is f l / |<U>|."""
    t = np.array([r["time"] for r in history], float)
    U = np.array([r["U"] for r in history], float)
    sig = unsteady_signature(t, U)
    vec = [r.get("U_vector") for r in history]
    best = None                       # the transverse component that fluctuates most
    if direction is not None and vec and all(v is not None for v in vec) and t.size >= 16:
        V = np.array(vec, float)
        e = np.asarray(direction, float)
        e = e / np.linalg.norm(e)
        across = V - np.outer(V @ e, e)
        for a in range(V.shape[1]):
            tone = _tone(t, across[:, a])
            if tone[0] is not None and (best is None or tone[1] > best[1]):
                best = tone
    last = t >= t[0] + 0.5 * (t[-1] - t[0]) if t.size else t.astype(bool)
    if sig is None:
        if best is None or not U[last].size:
            return None
        mean = float(np.mean(U[last]))
        f, rms, share, growth = best
        if mean == 0.0 or rms < UNSTEADY_FLUCTUATION * abs(mean) or \
                not (1.0 / SATURATED_GROWTH <= growth <= SATURATED_GROWTH):
            return None
        _, u_rms, _, _ = _tone(t, U)
        sig = {"mean_velocity": mean, "fluctuation": u_rms / abs(mean), "frequency": f,
               "kind": "periodic" if share >= PERIODIC_SHARE else "chaotic",
               "peak_share": share, "detected_from": "superficial velocity across the force"}
    out = dict(sig)
    out.setdefault("detected_from", "U")
    out["frequency_from"] = "U"
    out["averaged_over_s"] = float(t[-1] - t[last][0])
    if best is not None:
        if best[1] > sig["fluctuation"] * abs(sig["mean_velocity"]):
            out["frequency"] = best[0]
            out["frequency_from"] = "superficial velocity across the force"
            out["transverse_fluctuation"] = best[1] / abs(sig["mean_velocity"])
            out["transverse_amplitude_growth"] = best[3]
        out["mean_velocity_vector"] = np.array(vec, float)[last].mean(axis=0).tolist()
    out["strouhal"] = out["frequency"] * length / abs(sig["mean_velocity"])
    return out


def _lstsq(x, y):
    """y = a + b x by least squares: (a, b, se_a, se_b); standard errors from the residuals
    (None with two points)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    A = np.stack([np.ones_like(x), x], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    if len(x) <= 2:
        return float(coef[0]), float(coef[1]), None, None
    r = y - A @ coef
    s2 = float(r @ r) / (len(x) - 2)
    cov = s2 * np.linalg.inv(A.T @ A)
    return float(coef[0]), float(coef[1]), float(math.sqrt(cov[0, 0])), \
        float(math.sqrt(cov[1, 1]))


def intrinsic_permeability(points: list[Point]) -> tuple[float, float | None]:
    """The creeping limit k and its standard error (None from fewer than three points):
    1/k_app = 1/k + c Re^2 over the steady points within CREEPING_FIT of the lowest-Re k_app."""
    steady = sorted((p for p in points if p.converged), key=lambda p: p.re)
    if not steady:
        raise RegimeError("no steady point: the intrinsic permeability needs at least one run "
                          "that reached its steady state")
    k_low = steady[0].k_app
    near = [p for p in steady if abs(p.k_app / k_low - 1) <= CREEPING_FIT]
    if len(near) == 1:
        return k_low, None
    a, _, se_a, _ = _lstsq([p.re ** 2 for p in near], [1.0 / p.k_app for p in near])
    if a <= 0:
        return k_low, None
    return 1.0 / a, (se_a / a ** 2 if se_a is not None else None)


def classify(points: list[Point], length: float, density: float,
             viscosity: float) -> dict:
    """The regime map of ``points`` (see the module's docstring). ``length`` is the Reynolds
    number's length (m), ``density`` (kg/m^3) and ``viscosity`` (dynamic, Pa s) the fluid's.
    Sets each point's ``regime`` and returns the map: the intrinsic k, the fits, the
    transitions and one row per point."""
    if len(points) < 2:
        raise RegimeError(f"{len(points)} point(s): a regime map needs at least two Reynolds "
                          "numbers")
    for p in points:
        if not (p.re > 0 and math.isfinite(p.re)):
            raise RegimeError(f"case {p.case or '?'}: Reynolds number {p.re!r}; allowed: a "
                              "finite number > 0 (a run with no flow has no regime)")
        if p.converged and not (p.k_app > 0 and math.isfinite(p.k_app)):
            raise RegimeError(f"case {p.case or '?'}: apparent permeability {p.k_app!r}; "
                              "allowed: a finite number > 0")
    pts = sorted(points, key=lambda p: p.re)
    for p in pts:
        if p.converged:
            p.unsteady = None
        elif p.unsteady is None and p.history is not None:
            p.unsteady = unsteady_signature(*p.history)
    k, k_se = intrinsic_permeability(pts)
    # the steady points: converged, and not found unstable (a steady state whose test found
    # it unstable and whose flow the run could not march is labelled "unstable")
    steady = [p for p in pts if p.converged and p.stable is not False]
    D = np.array([k / p.k_app - 1.0 for p in steady])
    lre = np.log([p.re for p in steady])
    expo = np.full(len(steady), np.nan)
    pos = D > 0
    for i in range(len(steady)):
        nb = [j for j in (i - 1, i, i + 1) if 0 <= j < len(steady) and pos[j]]
        if len(nb) >= 2 and pos[i]:
            expo[i] = np.polyfit(lre[nb], np.log(D[nb]), 1)[0]
    for p, d, n in zip(steady, D, expo):
        if abs(1.0 - p.k_app / k) <= CREEPING_TOL:
            p.regime = "creeping"
        elif np.isfinite(n) and n < EXPONENT_SPLIT:
            p.regime = "forchheimer"
        else:
            p.regime = "weak_inertia"
    for p in pts:
        if p.unsteady:
            p.regime = "unsteady"
        elif p.stable is False:
            p.regime = "unstable"
        elif not p.converged:
            p.regime = "not_converged"
    out = {"intrinsic_permeability": k, "intrinsic_permeability_se": k_se,
           "reynolds_length": length, "creeping_tolerance": CREEPING_TOL,
           "exponent_split": EXPONENT_SPLIT}
    # weak inertia: k / k_app - 1 = b Re^2 (through the origin) over the points that follow
    # it: the weak-inertia points, and the creeping ones whose deviation is measurable
    # (above WEAK_FLOOR) and already grows as Re^2 (the cubic correction starts at Re -> 0;
    # the 1% creeping tolerance only says where it matters)
    wi = [p for p, d, n in zip(steady, D, expo) if p.regime == "weak_inertia"
          or (p.regime == "creeping" and d > WEAK_FLOOR and np.isfinite(n)
              and n >= EXPONENT_SPLIT)]
    if wi:
        x = np.array([p.re ** 2 for p in wi])
        y = np.array([k / p.k_app - 1.0 for p in wi])
        b = float(x @ y / (x @ x))
        se = (float(math.sqrt(((y - b * x) @ (y - b * x)) / (len(x) - 1) / (x @ x)))
              if len(x) > 1 else None)
        out["weak_inertia"] = {"law": "k / k_app - 1 = b Re^2", "b": b, "b_se": se,
                               "re_range": [wi[0].re, wi[-1].re], "points": len(wi),
                               "creeping_points": sum(p.regime == "creeping" for p in wi)}
    # Forchheimer: 1/k_app = 1/k_F + beta rho U / mu over the Forchheimer points
    fo = [p for p in steady if p.regime == "forchheimer"]
    if len(fo) >= 2:
        x = [density * p.superficial_velocity / viscosity for p in fo]
        a, beta, se_a, se_b = _lstsq(x, [1.0 / p.k_app for p in fo])
        out["forchheimer"] = {"law": "1/k_app = 1/k_F + beta rho U / mu", "beta": beta,
                              "beta_se": se_b, "beta_times_length": beta * length,
                              "k_F": 1.0 / a if a > 0 else None,
                              "re_range": [fo[0].re, fo[-1].re], "points": len(fo)}
    uns = [p for p in pts if p.regime == "unsteady"]
    onset = _onset(pts)
    if uns or onset:
        p0 = uns[0] if uns else None
        out["unsteady"] = {"onset_re_above": p0.re if p0 else None, "points": len(uns),
                           "strouhal": [p.unsteady["frequency"] * length
                                        / abs(p.unsteady["mean_velocity"]) for p in uns],
                           "fluctuation": [p.unsteady["fluctuation"] for p in uns],
                           "kind": [p.unsteady["kind"] for p in uns],
                           "first_mean_velocity": p0.unsteady["mean_velocity"] if p0 else None,
                           **(onset or {"onset_re": None})}
    trans = []
    for a_, b_ in zip(pts, pts[1:]):
        if a_.regime != b_.regime:
            at = math.sqrt(a_.re * b_.re)
            if b_.regime == "unsteady" and onset and onset["onset_between"] == [a_.re, b_.re]:
                at = onset["onset_re"]
            trans.append({"from": a_.regime, "to": b_.regime, "re": at,
                          "between": [a_.re, b_.re]})
    out["transitions"] = trans
    out["points"] = [{"case": p.case, "re": p.re, "k_app": p.k_app,
                      "k_app_over_k": p.k_app / k if p.converged else
                      (_unsteady_k(p, k) if p.unsteady else None),
                      "mode": p.mode, "regime": p.regime, "converged": p.converged,
                      "growth_rate_advective": p.growth_rate,
                      "unsteady": p.unsteady} for p in pts]
    return out


def _onset(pts) -> dict | None:
    """The onset of unsteady flow from the stability tests (run.stability_periods): between
    the last tested point found stable and the first found unstable above it, at the Re
    where their growth rates sigma l / U cross zero (linear interpolation) where they
    bracket zero, else at the geometric mean; None without such a pair. The verdicts, not
    the signs alone, bracket it: a rate at the floor of the march's drift fits a small
    slope of either sign, large in units of l / U at low Re."""
    tested = [p for p in pts if p.stable is not None]
    for a, b in zip(tested, tested[1:]):
        if a.stable and not b.stable:
            sa, sb = a.growth_rate, b.growth_rate
            if sa is not None and sb is not None and sa < 0 <= sb:
                re = a.re + (b.re - a.re) * (-sa) / (sb - sa)
            else:
                re = math.sqrt(a.re * b.re)
            return {"onset_re": re, "onset_between": [a.re, b.re],
                    "onset_from": "the stability tests (run.stability_periods)"}
    return None


def _unsteady_k(p: Point, k: float) -> float:
    """k_app of an unsteady run from its time-averaged velocity (same force as the last U)."""
    return p.k_app * p.unsteady["mean_velocity"] / p.superficial_velocity / k \
        if p.superficial_velocity else None
