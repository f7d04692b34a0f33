"""The studies behind ``swarm meanfield``: each runs the analysis and returns a
:class:`Report` (``success``, ``message`` and the JSON-ready summary); the command only
parses its arguments, calls one of these and prints.

* :func:`simulation_report`  one run of the delay equation, its state and frequencies;
* :func:`branch_study`       families against tau at fixed a for several eps (Fig. 7);
* :func:`locus_study`        torus and Hopf loci in (a, tau) for several eps (Fig. 8);
* :func:`equilibria_report`  the rest state and translating states with exponents;
* :func:`floquet_check`      multipliers of one orbit by two independent methods.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import ParameterError
from .params import CollocationSettings, MeanFieldParams


@dataclass
class Report:
    """Outcome of a study: ``data`` is its summary (what ``--json`` prints)."""

    data: dict
    success: bool = True
    message: str = ""
    #: objects the figures are drawn from (not part of the summary)
    extra: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        return self.data


def _pair(z) -> list[float]:
    return [complex(z).real, complex(z).imag]


def _quiet(_msg: str) -> None:
    return None


# ---- simulate --------------------------------------------------------------------------

def simulation_report(params: MeanFieldParams, settings, history, history_name: str) -> Report:
    """Integrate the mean field from ``history`` and summarize the state it settles on."""
    from .analysis import summarize_run
    from .integrate import simulate
    run = simulate(params, settings, history)
    summary = summarize_run(run)
    data = {"command": "meanfield simulate", "success": run.success, "message": run.message,
            "params": params.to_dict(), "settings": settings.to_dict(), "history": history_name,
            **summary.to_dict(), "wall_time_s": run.wall_time, "plots": []}
    return Report(data, run.success, run.message, {"run": run, "summary": summary})


# ---- branch ----------------------------------------------------------------------------

def _circle_results(base, tau_range, log):
    from .circle_families import circle_families
    fams = circle_families(base, "tau", tau_range)
    families, special = [], []
    for fam in fams:
        pts = [{"tau": q.p, "norm": q.orbit.norm, "amplitude": q.orbit.rho, "period": q.orbit.period,
                "stable": q.stable} for q in fam.points if tau_range[0] <= q.p <= tau_range[1]]
        families.append({"family": "circle", "points": pts})
        for s in fam.special:
            if s.kind in ("translation", "range"):
                continue
            d = s.to_dict()
            if s.kind == "hopf":
                d["family"] = "circle (born at the rest state's Hopf)"
            special.append(d)
    log(f"    circles: {len(fams)} families, {len(special)} special points")
    return families, special


def _line_results(base, tau_range, n_seeds, coll, log):
    from .families import line_families
    fams = line_families(base, tau_range, n_seeds, coll, log=log)
    families, special = [], []
    for fam in fams:
        pts = [{"tau": q.p, "norm": q.orbit.norm, "amplitude": q.orbit.amplitude,
                "period": q.orbit.period, "drift": float(q.orbit.drift[0]), "stable": q.stable,
                "dominant_multiplier": _pair(q.multipliers[0]) if q.multipliers.size else None}
               for q in fam.branch.points]
        families.append({"family": fam.kind, "points": pts, "message": fam.branch.message})
        for s in fam.branch.special:
            d = s.to_dict()
            d["family"] = fam.kind
            special.append(d)
    log(f"    line/galloping: {len(fams)} families, {len(special)} special points")
    return families, special


def _dedupe(special: list[dict]) -> list[dict]:
    """Sorted by tau; one entry per (kind, family, tau to 1e-6) — a family met from two
    seeds reports its special points twice."""
    out = []
    for d in sorted(special, key=lambda d: d["tau"]):
        if any(o["kind"] == d["kind"] and o.get("family") == d.get("family")
               and abs(o["tau"] - d["tau"]) < 1e-6 for o in out):
            continue
        out.append(d)
    return out


BRANCH_FAMILIES = ("circle", "line")


def check_families(families) -> set[str]:
    """The set of family names, checked (circle and/or line)."""
    wanted = {str(x).strip() for x in families if str(x).strip()}
    if not wanted or not wanted <= set(BRANCH_FAMILIES):
        raise ParameterError("families", ",".join(map(str, families)), "must be circle, line or circle,line")
    return wanted


def branch_study(a: float, eps_list, tau_range: tuple[float, float], k: float | None,
                 families=BRANCH_FAMILIES, n_seeds: int = 40,
                 collocation: CollocationSettings | None = None,
                 log: Callable[[str], None] | None = None) -> Report:
    """For each eps: every circle family (exact), the rest state's and translating
    states' Hopf points, and (smooth H only) the line and galloping families followed by
    collocation, with their special points (deduplicated, sorted by tau)."""
    log = log or _quiet
    coll = collocation or CollocationSettings(intervals=80, degree=7)
    wanted = check_families(families)
    for e in eps_list:
        MeanFieldParams(a=a, tau=tau_range[0], eps=e, k=k)  # validate every eps first
    from .equilibria import rest_hopf_points, translating_hopf_points
    start = time.perf_counter()
    results, notes = [], []
    if k is None and "line" in wanted:
        notes.append("line/galloping orbits need a smooth H for Newton's method: skipped for the "
                     "sharp step (circles are exact for either)")
    for i, e in enumerate(eps_list):
        base = MeanFieldParams(a=a, tau=tau_range[0], eps=e, k=k)
        log(f"meanfield branch [{i + 1}/{len(eps_list)}] eps={e:g} a={a:g} {('k=%g' % k) if k else 'sharp'} "
            f"tau in [{tau_range[0]:g}, {tau_range[1]:g}]  ({time.perf_counter() - start:.0f}s)")
        fams, special = [], []
        if "circle" in wanted:
            f_, s_ = _circle_results(base, tau_range, log)
            fams += f_; special += s_
        special += [h.to_dict() for h in rest_hopf_points(base, tau_range)]
        if k is not None:
            special += [h.to_dict() for h in translating_hopf_points(base, tau_range)]
        if "line" in wanted and k is not None:
            f_, s_ = _line_results(base, tau_range, n_seeds, coll, log)
            fams += f_; special += s_
        results.append({"eps": e, "families": fams, "special_points": _dedupe(special)})
    data = {"command": "meanfield branch", "a": a, "k": k, "tau_range": list(tau_range),
            "collocation": coll.to_dict(), "notes": notes, "results": results,
            "special_points": [sp_ for r in results for sp_ in r["special_points"]],
            "wall_time_s": time.perf_counter() - start, "plots": []}
    return Report(data)


# ---- locus -----------------------------------------------------------------------------

def locus_study(eps_list, a_values, tau_range: tuple[float, float], k: float | None,
                progress: Callable[[str, str], Callable[[int, int], None] | None] | None = None,
                log: Callable[[str], None] | None = None) -> Report:
    """Torus points of circles (and, for a smooth H, Hopf points of translating states)
    continued over ``a_values`` for each eps. ``progress(name, unit)`` may return a
    callback(done, total) for each curve search."""
    from .locus import hopf_locus, locus_point_dict, torus_locus
    log = log or _quiet
    a_values = np.asarray(a_values, float)
    for e in eps_list:
        MeanFieldParams(a=float(a_values[0]), tau=tau_range[0], eps=e, k=k)
    start = time.perf_counter()
    curves, lost = [], []
    for i, e in enumerate(eps_list):
        base = MeanFieldParams(a=float(a_values[0]), tau=tau_range[0], eps=e, k=k)
        log(f"meanfield locus [{i + 1}/{len(eps_list)}] eps={e:g}: torus points "
            f"({time.perf_counter() - start:.0f}s)")
        prog = progress(f"  torus eps={e:g}", "a value") if progress else None
        for c in torus_locus(base, a_values, tau_range, progress=prog):
            curves.append({"kind": "torus", "family": "circle", "eps": e, "k": k,
                           "message": c.message, "points": [locus_point_dict(p) for p in c.points]})
            lost += [] if c.success else [f"torus eps={e:g}: {c.message}"]
        if k is not None:
            prog = progress(f"  hopf eps={e:g}", "a value") if progress else None
            for c in hopf_locus(base, a_values, tau_range, progress=prog):
                curves.append({"kind": "hopf", "family": "translating", "eps": e, "k": k,
                               "points": [p.to_dict() for p in c.points]})
                lost += [] if c.success else [f"hopf eps={e:g}: {c.message}"]
    points = [{"kind": c["kind"], **p} for c in curves for p in c["points"]]
    data = {"command": "meanfield locus", "k": k, "eps": list(eps_list), "a_values": a_values.tolist(),
            "tau_range": list(tau_range), "curves": curves, "points": points,
            "wall_time_s": time.perf_counter() - start, "plots": []}
    # a curve lost before the end of the a range is a result, not a failure of the study
    return Report(data, True, "; ".join(lost))


# ---- equilibria ------------------------------------------------------------------------

def equilibria_report(params: MeanFieldParams) -> Report:
    """The rest state (coupling, exponents, Hopf delay) and every translating state."""
    from .equilibria import (rest_coupling, rest_exponents, rest_hopf_frequency, rest_hopf_tau,
                             translating_states)
    h0 = rest_coupling(params)
    rest = rest_exponents(params)
    tr = translating_states(params)
    data = {"command": "meanfield equilibria", "params": params.to_dict(),
            "rest": {"h0": h0, "exponents": [_pair(m) for m in rest],
                     "hopf_tau": rest_hopf_tau(params.a, h0), "hopf_omega": rest_hopf_frequency(params.a, h0),
                     "a_h0_tau": params.a * h0 * params.tau},
            "translating": [{"speed": s.speed, "h": s.h, "stable": s.stable,
                             "exponents_along": [_pair(m) for m in s.nontrivial()[0][:4]],
                             "exponents_across": [_pair(m) for m in s.nontrivial()[1][:4]]} for s in tr]}
    return Report(data, extra={"rest": rest, "translating": tr})


# ---- floquet ---------------------------------------------------------------------------

def floquet_check(params: MeanFieldParams, family: str = "circle", index: int = 0,
                  collocation: CollocationSettings | None = None, simulate: bool = False) -> Report:
    """Multipliers of one orbit by two independent methods: a circle by its exact
    characteristic equation and by the collocation monodromy at two resolutions (and,
    with ``simulate``, the dominant exponent in a direct simulation); a line orbit by
    collocation at L and 2L intervals."""
    from .circles import circular_orbits
    from .collocation import Mesh
    from .floquet import floquet
    coll = collocation or CollocationSettings(intervals=40, degree=7)
    data = {"command": "meanfield floquet", "params": params.to_dict(), "family": family}
    if family == "circle":
        circles = circular_orbits(params)
        if not 0 <= index < len(circles):
            raise ParameterError("index", index, f"there are {len(circles)} circles at {params.label()}")
        c = circles[index]
        exact = c.nontrivial_exponents()
        exact_m = np.exp(exact * c.period)
        exact_m = exact_m[np.argsort(-np.abs(exact_m), kind="stable")]
        res = {L: floquet(c, Mesh.uniform(L, coll.degree)) for L in (coll.intervals // 2, coll.intervals)}
        fine = res[coll.intervals].nontrivial[:6]
        err = [float(np.min(np.abs(exact_m - m))) for m in fine]
        digits = -math.log10(max(max(err) / max(abs(fine[0]), 1e-300), 1e-17))
        data.update({"omega": c.omega, "rho": c.rho, "period": c.period,
                     "exact_multipliers": [_pair(m) for m in exact_m[:6]],
                     "collocation_multipliers": {str(L): [_pair(m) for m in fr.nontrivial[:6]]
                                                 for L, fr in res.items()},
                     "trivial_multipliers": [_pair(m) for m in res[coll.intervals].trivial],
                     "max_abs_difference": max(err), "agreeing_digits": digits})
        if simulate:
            from .validation import simulated_exponent
            mu_sim, fit = simulated_exponent(c)
            data["simulated_exponent"] = _pair(mu_sim)
            data["exact_dominant_exponent"] = _pair(exact[0])
            data["simulation_fit"] = fit
        return Report(data)
    if family != "line":
        raise ParameterError("family", family, "must be circle or line")
    from .families import seed_orbit
    from .orbits import solve_orbit
    if params.k is None:
        raise ParameterError("k", "sharp", "line orbits by collocation need a smooth H (a number)")
    orb = seed_orbit(params, coll)
    if orb is None:
        raise ParameterError("tau", params.tau, "the simulation ended on an equilibrium: no line orbit to seed")
    fine = solve_orbit(orb, coll.replace(intervals=2 * coll.intervals))
    blocks = {name: {b: floquet(o, block=b) for b in ("parallel", "transverse")}
              for name, o in (("L", orb), ("2L", fine))}
    data.update({"kind": orb.kind, "period": fine.period, "drift": fine.drift.tolist(),
                 "amplitude": fine.amplitude,
                 "multipliers": {name: {b: [_pair(m) for m in fr.nontrivial[:4]] for b, fr in bl.items()}
                                 for name, bl in blocks.items()},
                 "trivial_multipliers": {b: [_pair(m) for m in fr.trivial] for b, fr in blocks["2L"].items()}})
    diffs = [abs(blocks["L"][b].nontrivial[0] - blocks["2L"][b].nontrivial[0]) for b in ("parallel", "transverse")]
    data["max_abs_difference"] = float(max(diffs))
    data["agreeing_digits"] = -math.log10(max(max(diffs), 1e-17))
    return Report(data)
