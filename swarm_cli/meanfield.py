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


def _emit(rep, args, text) -> int:
    """Print the report: its summary as JSON, or ``text()`` and the plots written."""
    out = rep.to_dict()
    if args.json:
        common.emit_json(out)
    else:
        text()
        for pth in out.get("plots", ()):
            print(f"  plot {pth}")
    return 0 if rep.success else 1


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
    from swarmdelay.meanfield import SimulationSettings, circle_history, line_history
    from swarmdelay.meanfield.reports import simulation_report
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
    rep = simulation_report(params, settings, hist, args.history)
    out, run, summary = rep.to_dict(), rep.extra["run"], rep.extra["summary"]
    if plots:
        from swarmdelay.meanfield.plots import simulation_figure
        out["plots"].append(str(simulation_figure(run, summary, plots / f"simulate_{_tag(params)}.png")))

    def text():
        f1 = "-" if summary.f1 is None else f"{summary.f1:.6g}"
        f2 = "none" if summary.f2 is None else f"{summary.f2:.6g}"
        print(f"meanfield {params.label()}: {summary.state}, speed in [{summary.speed_range[0]:.4g}, "
              f"{summary.speed_range[1]:.4g}], drift {summary.drift_speed:.4g}; f1={f1}, second "
              f"frequency {f2}  ({run.wall_time:.2f} s)")
    return _emit(rep, args, text)


# ---- branch ----------------------------------------------------------------------------

def run_branch(args) -> int:
    a = _num("a", args.a)
    eps_list = _list("eps", args.eps)
    tau_range = _range("tau_range", args.tau_range)
    k = _k(args.k)
    from swarmdelay.meanfield.reports import branch_study, check_families
    families = check_families(args.families.split(","))
    n_seeds = _int("seeds", args.seeds)
    plots = _plots_dir(args.plots)
    from swarmdelay.meanfield import CollocationSettings
    coll = CollocationSettings(intervals=_int("intervals", args.intervals), degree=_int("degree", args.degree))
    rep = branch_study(a, eps_list, tau_range, k, sorted(families), n_seeds, coll,
                       log=lambda m: common.log(m, args.quiet))
    out = rep.to_dict()
    results, notes, wall = out["results"], out["notes"], out["wall_time_s"]
    if plots:
        from swarmdelay.meanfield.plots import branch_figure
        tag = f"a{a:g}_{'sharp' if k is None else 'k%g' % k}"
        out["plots"].append(str(branch_figure(results, a, k, plots / f"branch_{tag}.png")))
        if tau_range[1] - tau_range[0] > 2.0:
            zoom = (tau_range[0], tau_range[0] + 1.2)
            out["plots"].append(str(branch_figure(results, a, k, plots / f"branch_{tag}_zoom.png",
                                                  tau_window=zoom)))

    def text():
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
    return _emit(rep, args, text)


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
    from swarmdelay.meanfield.reports import locus_study
    from swarmdelay.progress import CountProgress
    a_values = np.linspace(a_lo, a_hi, n_a)
    rep = locus_study(eps_list, a_values, tau_range, k,
                      progress=lambda name, unit: CountProgress(name, unit, enabled=not args.quiet),
                      log=lambda m: common.log(m, args.quiet))
    out = rep.to_dict()
    curves, points, wall = out["curves"], out["points"], out["wall_time_s"]
    if plots:
        from swarmdelay.meanfield.plots import locus_figure
        out["plots"].append(str(locus_figure(curves, k, plots / f"locus_{'sharp' if k is None else 'k%g' % k}.png")))

    def text():
        print(f"meanfield locus {'sharp H' if k is None else 'k=%g' % k}: {len(a_values)} values of a in "
              f"[{a_lo:g}, {a_hi:g}], {len(points)} points  ({wall:.1f} s)")
        for c in curves:
            pts = c["points"]
            if not pts:
                continue
            print(f"  eps={c['eps']:g} {c['kind']:<5s} ({c['family']}): {len(pts)} points, "
                  f"a={pts[0]['a']:.4g} tau={pts[0]['tau']:.6f} ... a={pts[-1]['a']:.4g} tau={pts[-1]['tau']:.6f}")
    return _emit(rep, args, text)


# ---- equilibria ------------------------------------------------------------------------

def run_equilibria(args) -> int:
    params = _params(_num("a", args.a), _num("tau", args.tau), _num("eps", args.eps), _k(args.k))
    from swarmdelay.meanfield.reports import equilibria_report
    rep = equilibria_report(params)
    out = rep.to_dict()

    def text():
        rest = rep.extra["rest"]
        print(f"meanfield equilibria {params.label()}")
        print(f"  rest: h0={out['rest']['h0']:.6g}, a h0 tau={out['rest']['a_h0_tau']:.6g}, "
              f"Hopf tau_H={out['rest']['hopf_tau']:.8g}; "
              f"rightmost exponents {', '.join(f'{m:.5g}' for m in rest[:4])}")
        for s in rep.extra["translating"]:
            print(f"  translating speed={s.speed:.8g} (H={s.h:.4g}) {'stable' if s.stable else 'unstable'}; "
                  f"along {s.nontrivial()[0][0]:.5g}, across {s.nontrivial()[1][0]:.5g}")
    return _emit(rep, args, text)


# ---- floquet ---------------------------------------------------------------------------

def run_floquet(args) -> int:
    params = _params(_num("a", args.a), _num("tau", args.tau), _num("eps", args.eps), _k(args.k))
    from swarmdelay.meanfield import CollocationSettings
    from swarmdelay.meanfield.reports import floquet_check
    coll = CollocationSettings(intervals=_int("intervals", args.intervals), degree=_int("degree", args.degree))
    index = _int("index", args.index) if args.family == "circle" else 0
    rep = floquet_check(params, args.family, index, coll, args.simulate)
    out = rep.to_dict()

    def text():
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
    return _emit(rep, args, text)
