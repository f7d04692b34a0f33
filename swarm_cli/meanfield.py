"""``swarm meanfield``: the mean-field equation of the paper (Eq. MF_eqn) and its bifurcations.

Actions (``swarm meanfield ACTION --help`` for each):

* ``simulate``   integrate the delay equation (RK4, Hermite history), classify the state,
  power spectrum and frequencies (paper Figs. 5-6);
* ``branch``     families of periodic orbits against tau at fixed a, for several eps:
  circles (exact), line and galloping orbits (collocation), stability, special points
  (paper Fig. 7);
* ``locus``      torus points of circles, and Hopf points of translating states, in the
  (a, tau) plane for several eps (paper Fig. 8);
* ``equilibria`` the rest state and translating states with their exponents;
* ``floquet``    multipliers of one orbit by two independent methods.

Bad input gives one line naming the value and exit status 2; progress goes to stderr.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from . import common

DEFAULT_K = 100.0


# ---- parsing (errors become ParameterError: one line, exit 2) ---------------------------

def _num(name: str, text) -> float:
    from swarmdelay.errors import ParameterError
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ParameterError(name, text, "must be a number") from None
    if not math.isfinite(v):
        raise ParameterError(name, text, "must be finite")
    return v


def _int(name: str, text) -> int:
    from swarmdelay.errors import ParameterError
    try:
        return int(text)
    except (TypeError, ValueError):
        raise ParameterError(name, text, "must be an integer") from None


def _list(name: str, text) -> list[float]:
    from swarmdelay.errors import ParameterError
    parts = [p for p in str(text).split(",") if p.strip()]
    if not parts:
        raise ParameterError(name, text, "must be a comma-separated list of numbers")
    return [_num(name, p) for p in parts]


def _range(name: str, text) -> tuple[float, float]:
    from swarmdelay.errors import ParameterError
    vals = _list(name, text)
    if len(vals) != 2 or not vals[0] < vals[1]:
        raise ParameterError(name, text, "must be LOW,HIGH with LOW < HIGH")
    return vals[0], vals[1]


def _k(text):
    if text is None:
        return DEFAULT_K
    if str(text).strip().lower() in ("sharp", "none", "null"):
        return None
    return _num("k", text)


def _params(a, tau, eps, k):
    from swarmdelay.meanfield import MeanFieldParams
    return MeanFieldParams(a=a, tau=tau, eps=eps, k=k)


def _plots_dir(text) -> Path | None:
    if not text:
        return None
    path = common.check_output_dir(text, "--plots")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _tag(p) -> str:
    k = "sharp" if p.k is None else f"k{p.k:g}"
    return f"a{p.a:g}_tau{p.tau:g}_eps{p.eps:g}_{k}"


def _add_common(p: argparse.ArgumentParser, k_default: str) -> None:
    p.add_argument("--k", default=None, metavar="K|sharp",
                   help=f"steepness of H = arctan(k x)/pi + 1/2, or 'sharp' (default {k_default})")
    p.add_argument("--plots", default=None, metavar="DIR", help="write PNG figures into DIR")
    common.add_output_flags(p)


def register(sub) -> None:
    p = sub.add_parser("meanfield", help="mean-field delay equation: simulate, orbits, Floquet, bifurcations",
                       description="The mean-field equation of the paper (Eq. MF_eqn) and its "
                       "bifurcations: simulate, branch (Fig. 7), locus (Fig. 8), equilibria, floquet.")
    msub = p.add_subparsers(dest="mf_command", metavar="ACTION", required=True)

    s = msub.add_parser("simulate", help="integrate the mean field; spectrum and frequencies (Figs. 5-6)",
                        description="RK4 with cubic Hermite history (tau a whole number of steps dt). "
                        "Prints the state the run settles on and the frequencies of R_x.")
    s.add_argument("--a", default="0.64"); s.add_argument("--tau", default="1.6")
    s.add_argument("--eps", default="0.01")
    s.add_argument("--dt", default="0.01", help="step (tau/dt must be whole; default 0.01)")
    s.add_argument("--t-end", dest="t_end", default="3000")
    s.add_argument("--transient", default=None, help="discarded start (default: half of t-end)")
    s.add_argument("--history", default="line", choices=("line", "circle"),
                   help="initial history: oscillation along x (with a small y part) or a circle")
    s.add_argument("--amplitude", default="1.0", help="size of the initial history (length)")
    _add_common(s, "sharp")
    s.set_defaults(func=run_simulate, k_sharp_default=True)

    b = msub.add_parser("branch", help="orbit families against tau at fixed a (Fig. 7)",
                        description="For each eps: all circles (exact closed form, exponents of the "
                        "co-rotating frame), line and galloping orbits (collocation, smooth H only) "
                        "followed in tau, with stability and located special points.")
    b.add_argument("--a", default="0.68")
    b.add_argument("--eps", default="0.01,0.1,0.25,0.5", help="comma-separated list")
    b.add_argument("--tau-range", dest="tau_range", default="1.4,9.5", metavar="LOW,HIGH")
    b.add_argument("--families", default="circle,line",
                   help="circle and/or line (line includes galloping); default both")
    b.add_argument("--seeds", default="40", help="simulations (evenly spaced in tau) seeding line/galloping families")
    b.add_argument("--intervals", default="80"); b.add_argument("--degree", default="7")
    _add_common(b, f"{DEFAULT_K:g}")
    b.set_defaults(func=run_branch)

    lo = msub.add_parser("locus", help="torus and Hopf loci in (a, tau) for several eps (Fig. 8)",
                         description="Torus points of circles continued in a (secant corrector on "
                         "Re mu), and Hopf points of translating states (onset of galloping, smooth H).")
    lo.add_argument("--eps", default="0.01,0.1,0.25,0.5")
    lo.add_argument("--a-range", dest="a_range", default="0.6,3.0", metavar="LOW,HIGH")
    lo.add_argument("--n-a", dest="n_a", default="25", help="number of a values (default 25)")
    lo.add_argument("--tau-range", dest="tau_range", default="0.3,12", metavar="LOW,HIGH")
    _add_common(lo, f"{DEFAULT_K:g}")
    lo.set_defaults(func=run_locus)

    e = msub.add_parser("equilibria", help="rest state and translating states with exponents")
    e.add_argument("--a", default="0.68"); e.add_argument("--tau", default="1.6")
    e.add_argument("--eps", default="0.01")
    _add_common(e, f"{DEFAULT_K:g}")
    e.set_defaults(func=run_equilibria)

    f = msub.add_parser("floquet", help="multipliers of one orbit by two independent methods",
                        description="circle: co-rotating characteristic equation vs collocation "
                        "monodromy (and, with --simulate, growth rate in a direct simulation); "
                        "line/galloping: collocation at two resolutions.")
    f.add_argument("--family", default="circle", choices=("circle", "line"))
    f.add_argument("--a", default="0.68"); f.add_argument("--tau", default="2.5")
    f.add_argument("--eps", default="0.1")
    f.add_argument("--index", default="0", help="which circle (0 = fastest rotation)")
    f.add_argument("--intervals", default="40"); f.add_argument("--degree", default="7")
    f.add_argument("--simulate", action="store_true",
                   help="circle: also measure the dominant exponent in a direct simulation")
    _add_common(f, f"{DEFAULT_K:g}")
    f.set_defaults(func=run_floquet)


# ---- simulate --------------------------------------------------------------------------

def run_simulate(args) -> int:
    from swarmdelay.errors import ParameterError
    k = None if args.k is None else _k(args.k)
    params = _params(_num("a", args.a), _num("tau", args.tau), _num("eps", args.eps), k)
    t_end = _num("t_end", args.t_end)
    transient = 0.5 * t_end if args.transient is None else _num("transient", args.transient)
    amp = _num("amplitude", args.amplitude)
    if not amp > 0:
        raise ParameterError("amplitude", amp, "must be > 0")
    plots = _plots_dir(args.plots)
    from swarmdelay.meanfield import SimulationSettings, circle_history, line_history, simulate
    from swarmdelay.meanfield.analysis import summarize_run
    settings = SimulationSettings(dt=_num("dt", args.dt), t_end=t_end, transient=transient)
    from swarmdelay.meanfield.integrate import delay_steps
    delay_steps(params, settings.dt)  # fail before any output
    if args.history == "circle":
        hist = circle_history(amp, 1.0)
    else:
        base, perp = line_history(amp, 0.6), line_history(1e-3 * amp, 0.6, (0.0, 1.0))

        def hist(t):
            r1, v1 = base(t)
            r2, v2 = perp(t)
            return r1 + r2, v1 + v2
    common.log(f"meanfield simulate: {params.label()} dt={settings.dt:g} t_end={t_end:g}", args.quiet)
    run = simulate(params, settings, hist)
    summary = summarize_run(run)
    out = {"command": "meanfield simulate", "success": run.success, "message": run.message,
           "params": params.to_dict(), "settings": settings.to_dict(), "history": args.history,
           **summary.to_dict(), "wall_time_s": run.wall_time, "plots": []}
    if plots:
        from swarmdelay.meanfield.plots import simulation_figure
        out["plots"].append(str(simulation_figure(run, summary, plots / f"simulate_{_tag(params)}.png")))
    if args.json:
        common.emit_json(out)
    else:
        f1 = "-" if summary.f1 is None else f"{summary.f1:.6g}"
        f2 = "none" if summary.f2 is None else f"{summary.f2:.6g}"
        print(f"meanfield {params.label()}: {summary.state}, speed in [{summary.speed_range[0]:.4g}, "
              f"{summary.speed_range[1]:.4g}], drift {summary.drift_speed:.4g}; f1={f1}, second "
              f"frequency {f2}  ({run.wall_time:.2f} s)")
        for pth in out["plots"]:
            print(f"  plot {pth}")
    return 0 if run.success else 1


# ---- branch ----------------------------------------------------------------------------

def _circle_results(base, tau_range, quiet):
    from swarmdelay.meanfield.circle_families import circle_families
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
    common.log(f"    circles: {len(fams)} families, {len(special)} special points", quiet)
    return families, special


def _line_results(base, tau_range, n_seeds, coll, quiet):
    from swarmdelay.meanfield.families import line_families
    fams = line_families(base, tau_range, n_seeds, coll, log=lambda m: common.log(m, quiet))
    families, special = [], []
    for fam in fams:
        pts = [{"tau": q.p, "norm": q.orbit.norm, "amplitude": q.orbit.amplitude,
                "period": q.orbit.period, "drift": float(q.orbit.drift[0]), "stable": q.stable,
                "dominant_multiplier": [complex(q.multipliers[0]).real, complex(q.multipliers[0]).imag]
                if q.multipliers.size else None}
               for q in fam.branch.points]
        families.append({"family": fam.kind, "points": pts, "message": fam.branch.message})
        for s in fam.branch.special:
            d = s.to_dict()
            d["family"] = fam.kind
            special.append(d)
    common.log(f"    line/galloping: {len(fams)} families, {len(special)} special points", quiet)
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


def run_branch(args) -> int:
    from swarmdelay.errors import ParameterError
    a = _num("a", args.a)
    eps_list = _list("eps", args.eps)
    tau_range = _range("tau_range", args.tau_range)
    k = _k(args.k)
    fams_wanted = {x.strip() for x in args.families.split(",") if x.strip()}
    if not fams_wanted or not fams_wanted <= {"circle", "line"}:
        raise ParameterError("families", args.families, "must be circle, line or circle,line")
    n_seeds = _int("seeds", args.seeds)
    plots = _plots_dir(args.plots)
    from swarmdelay.meanfield import CollocationSettings
    from swarmdelay.meanfield.equilibria import rest_hopf_points, translating_hopf_points
    coll = CollocationSettings(intervals=_int("intervals", args.intervals), degree=_int("degree", args.degree))
    for e in eps_list:
        _params(a, tau_range[0], e, k)  # validate every eps before the long part
    start = time.perf_counter()
    results, notes = [], []
    if k is None and "line" in fams_wanted:
        notes.append("line/galloping orbits need a smooth H for Newton's method: skipped for the "
                     "sharp step (circles are exact for either)")
    for i, e in enumerate(eps_list):
        base = _params(a, tau_range[0], e, k)
        common.log(f"meanfield branch [{i + 1}/{len(eps_list)}] eps={e:g} a={a:g} {('k=%g' % k) if k else 'sharp'} "
                   f"tau in [{tau_range[0]:g}, {tau_range[1]:g}]  ({time.perf_counter() - start:.0f}s)",
                   args.quiet)
        families, special = [], []
        if "circle" in fams_wanted:
            f_, s_ = _circle_results(base, tau_range, args.quiet)
            families += f_; special += s_
        special += [h.to_dict() for h in rest_hopf_points(base, tau_range)]
        if k is not None:
            special += [h.to_dict() for h in translating_hopf_points(base, tau_range)]
        if "line" in fams_wanted and k is not None:
            f_, s_ = _line_results(base, tau_range, n_seeds, coll, args.quiet)
            families += f_; special += s_
        special = _dedupe(special)
        results.append({"eps": e, "families": families, "special_points": special})
    wall = time.perf_counter() - start
    out = {"command": "meanfield branch", "a": a, "k": k, "tau_range": list(tau_range),
           "collocation": coll.to_dict(), "notes": notes, "results": results,
           "special_points": [sp_ for r in results for sp_ in r["special_points"]],
           "wall_time_s": wall, "plots": []}
    if plots:
        from swarmdelay.meanfield.plots import branch_figure
        tag = f"a{a:g}_{'sharp' if k is None else 'k%g' % k}"
        out["plots"].append(str(branch_figure(results, a, k, plots / f"branch_{tag}.png")))
        if tau_range[1] - tau_range[0] > 2.0:
            zoom = (tau_range[0], tau_range[0] + 1.2)
            out["plots"].append(str(branch_figure(results, a, k, plots / f"branch_{tag}_zoom.png",
                                                  tau_window=zoom)))
    if args.json:
        common.emit_json(out)
    else:
        print(f"meanfield branch a={a:g} {'sharp H' if k is None else 'k=%g' % k}, tau in "
              f"[{tau_range[0]:g}, {tau_range[1]:g}]  ({wall:.1f} s)")
        for n in notes:
            print(f"  note: {n}")
        for r in results:
            print(f"  eps={r['eps']:g}: {len(r['families'])} families")
            for sp_ in r["special_points"]:
                lam = sp_.get("critical_multiplier")
                lam_s = "" if not lam else f"  multiplier {lam[0]:+.6f}{lam[1]:+.6f}i |.|={math.hypot(*lam):.9f}"
                print(f"    {sp_['kind']:<15s} {sp_.get('family', ''):<11.11s} tau={sp_['tau']:.9f} "
                      f"period={sp_['period']:.6g}{lam_s}")
        for pth in out["plots"]:
            print(f"  plot {pth}")
    return 0


# ---- locus -----------------------------------------------------------------------------

def run_locus(args) -> int:
    from swarmdelay.errors import ParameterError
    import numpy as np
    eps_list = _list("eps", args.eps)
    a_lo, a_hi = _range("a_range", args.a_range)
    n_a = _int("n_a", args.n_a)
    if n_a < 2:
        raise ParameterError("n_a", n_a, "must be an integer >= 2")
    tau_range = _range("tau_range", args.tau_range)
    k = _k(args.k)
    for e in eps_list:
        _params(a_lo, tau_range[0], e, k)
    plots = _plots_dir(args.plots)
    from swarmdelay.meanfield.locus import hopf_locus, torus_locus
    a_values = np.linspace(a_lo, a_hi, n_a)
    start = time.perf_counter()
    curves = []
    for i, e in enumerate(eps_list):
        base = _params(a_lo, tau_range[0], e, k)
        label = f"locus [{i + 1}/{len(eps_list)}] eps={e:g}"
        common.log(f"meanfield {label}: torus points ({time.perf_counter() - start:.0f}s)", args.quiet)
        from swarmdelay.progress import CountProgress
        prog = CountProgress(f"  torus eps={e:g}", "a value", enabled=not args.quiet)
        for c in torus_locus(base, a_values, tau_range, progress=prog):
            curves.append({"kind": "torus", "family": "circle", "eps": e, "k": k,
                           "message": c.message, "points": [p.to_dict() for p in c.points]})
        if k is not None:
            prog = CountProgress(f"  hopf eps={e:g}", "a value", enabled=not args.quiet)
            for c in hopf_locus(base, a_values, tau_range, progress=prog):
                curves.append({"kind": "hopf", "family": "translating", "eps": e, "k": k,
                               "points": [p.to_dict() for p in c]})
    wall = time.perf_counter() - start
    points = [{"kind": c["kind"], **p} for c in curves for p in c["points"]]
    out = {"command": "meanfield locus", "k": k, "eps": eps_list, "a_values": a_values.tolist(),
           "tau_range": list(tau_range), "curves": curves, "points": points,
           "wall_time_s": wall, "plots": []}
    if plots:
        from swarmdelay.meanfield.plots import locus_figure
        out["plots"].append(str(locus_figure(curves, k, plots / f"locus_{'sharp' if k is None else 'k%g' % k}.png")))
    if args.json:
        common.emit_json(out)
    else:
        print(f"meanfield locus {'sharp H' if k is None else 'k=%g' % k}: {len(a_values)} values of a in "
              f"[{a_lo:g}, {a_hi:g}], {len(points)} points  ({wall:.1f} s)")
        for c in curves:
            pts = c["points"]
            if not pts:
                continue
            print(f"  eps={c['eps']:g} {c['kind']:<5s} ({c['family']}): {len(pts)} points, "
                  f"a={pts[0]['a']:.4g} tau={pts[0]['tau']:.6f} ... a={pts[-1]['a']:.4g} tau={pts[-1]['tau']:.6f}")
        for pth in out["plots"]:
            print(f"  plot {pth}")
    return 0


# ---- equilibria ------------------------------------------------------------------------

def run_equilibria(args) -> int:
    params = _params(_num("a", args.a), _num("tau", args.tau), _num("eps", args.eps), _k(args.k))
    from swarmdelay.meanfield.equilibria import (rest_coupling, rest_exponents, rest_hopf_frequency,
                                        rest_hopf_tau, translating_states)
    h0 = rest_coupling(params)
    rest = rest_exponents(params)
    tr = translating_states(params)
    cz = lambda z: [complex(z).real, complex(z).imag]  # noqa: E731
    out = {"command": "meanfield equilibria", "params": params.to_dict(),
           "rest": {"h0": h0, "exponents": [cz(m) for m in rest],
                    "hopf_tau": rest_hopf_tau(params.a, h0), "hopf_omega": rest_hopf_frequency(params.a, h0),
                    "a_h0_tau": params.a * h0 * params.tau},
           "translating": [{"speed": s.speed, "h": s.h, "stable": s.stable,
                            "exponents_along": [cz(m) for m in s.nontrivial()[0][:4]],
                            "exponents_across": [cz(m) for m in s.nontrivial()[1][:4]]} for s in tr]}
    if args.json:
        common.emit_json(out)
    else:
        print(f"meanfield equilibria {params.label()}")
        print(f"  rest: h0={h0:.6g}, a h0 tau={out['rest']['a_h0_tau']:.6g}, Hopf tau_H={out['rest']['hopf_tau']:.8g}; "
              f"rightmost exponents {', '.join(f'{m:.5g}' for m in rest[:4])}")
        for s in tr:
            print(f"  translating speed={s.speed:.8g} (H={s.h:.4g}) {'stable' if s.stable else 'unstable'}; "
                  f"along {s.nontrivial()[0][0]:.5g}, across {s.nontrivial()[1][0]:.5g}")
    return 0


# ---- floquet ---------------------------------------------------------------------------

def run_floquet(args) -> int:
    import numpy as np
    from swarmdelay.errors import ParameterError
    params = _params(_num("a", args.a), _num("tau", args.tau), _num("eps", args.eps), _k(args.k))
    from swarmdelay.meanfield import CollocationSettings, Mesh, circular_orbits, floquet
    coll = CollocationSettings(intervals=_int("intervals", args.intervals), degree=_int("degree", args.degree))
    cz = lambda z: [complex(z).real, complex(z).imag]  # noqa: E731
    out = {"command": "meanfield floquet", "params": params.to_dict(), "family": args.family}
    if args.family == "circle":
        circles = circular_orbits(params)
        idx = _int("index", args.index)
        if not 0 <= idx < len(circles):
            raise ParameterError("index", idx, f"there are {len(circles)} circles at {params.label()}")
        c = circles[idx]
        exact = c.nontrivial_exponents()
        exact_m = np.exp(exact * c.period)
        exact_m = exact_m[np.argsort(-np.abs(exact_m), kind="stable")]
        res = {}
        for L in (coll.intervals // 2, coll.intervals):
            fr = floquet(c, Mesh.uniform(L, coll.degree))
            res[L] = fr
        fine = res[coll.intervals].nontrivial[:6]
        err = [float(np.min(np.abs(exact_m - m))) for m in fine]
        digits = -math.log10(max(max(err) / max(abs(fine[0]), 1e-300), 1e-17))
        out.update({"omega": c.omega, "rho": c.rho, "period": c.period,
                    "exact_multipliers": [cz(m) for m in exact_m[:6]],
                    "collocation_multipliers": {str(L): [cz(m) for m in fr.nontrivial[:6]] for L, fr in res.items()},
                    "trivial_multipliers": [cz(m) for m in res[coll.intervals].trivial],
                    "max_abs_difference": max(err), "agreeing_digits": digits})
        if args.simulate:
            from swarmdelay.meanfield.validation import simulated_exponent
            mu_sim, fit = simulated_exponent(c)
            out["simulated_exponent"] = cz(mu_sim)
            out["exact_dominant_exponent"] = cz(exact[0])
            out["simulation_fit"] = fit
    else:
        from swarmdelay.meanfield.families import seed_orbit
        from swarmdelay.meanfield.orbits import solve_orbit
        if params.k is None:
            raise ParameterError("k", "sharp", "line orbits by collocation need a smooth H (a number)")
        orb = seed_orbit(params, coll)
        if orb is None:
            raise ParameterError("tau", params.tau, "the simulation ended on an equilibrium: no line orbit to seed")
        fine = solve_orbit(orb, coll.replace(intervals=2 * coll.intervals))
        blocks = {}
        for name, o in (("L", orb), ("2L", fine)):
            blocks[name] = {b: floquet(o, block=b) for b in ("parallel", "transverse")}
        out.update({"kind": orb.kind, "period": fine.period, "drift": fine.drift.tolist(),
                    "amplitude": fine.amplitude,
                    "multipliers": {name: {b: [cz(m) for m in fr.nontrivial[:4]] for b, fr in bl.items()}
                                    for name, bl in blocks.items()},
                    "trivial_multipliers": {b: [cz(m) for m in fr.trivial] for b, fr in blocks["2L"].items()}})
        diffs = [abs(blocks["L"][b].nontrivial[0] - blocks["2L"][b].nontrivial[0]) for b in ("parallel", "transverse")]
        out["max_abs_difference"] = float(max(diffs))
        out["agreeing_digits"] = -math.log10(max(max(diffs), 1e-17))
    if args.json:
        common.emit_json(out)
    else:
        print(f"meanfield floquet {args.family} {params.label()}: period {out['period']:.12g}")
        if args.family == "circle":
            for i, (e, m) in enumerate(zip(out["exact_multipliers"], out["collocation_multipliers"][str(coll.intervals)])):
                print(f"  {i}: exact {e[0]:+.12f}{e[1]:+.12f}i   collocation {m[0]:+.12f}{m[1]:+.12f}i")
            print(f"  trivial (collocation): {', '.join(f'{t[0]:.12f}{t[1]:+.1e}i' for t in out['trivial_multipliers'])}")
            if "simulated_exponent" in out:
                print(f"  dominant exponent: exact {complex(*out['exact_dominant_exponent']):.10f}, "
                      f"direct simulation {complex(*out['simulated_exponent']):.10f}")
        else:
            for b in ("parallel", "transverse"):
                print(f"  {b:<10s} L: {out['multipliers']['L'][b][0]}  2L: {out['multipliers']['2L'][b][0]}")
        print(f"  agreement: {out['agreeing_digits']:.1f} digits (max |difference| {out['max_abs_difference']:.2e})")
    return 0
