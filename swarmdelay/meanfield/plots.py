"""Figures of the mean-field analysis (matplotlib with the Agg backend, imported lazily).

Each function writes one PNG and returns its path: :func:`simulation_figure` (paper
Figs. 5-6: time series and power spectrum), :func:`branch_figure` (Fig. 7: orbit norm
against tau, stability, special points) and :func:`locus_figure` (Fig. 8: torus points in
the (a, tau) plane).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

SPECIAL_STYLE = {
    "torus": dict(marker="D", color="cyan", mec="k", ms=8, label="torus (Neimark-Sacker)"),
    "fold": dict(marker="s", color="k", ms=6, label="fold"),
    "branch_point": dict(marker="^", color="magenta", mec="k", ms=7, label="branch point (multiplier +1)"),
    "period_doubling": dict(marker="v", color="orange", mec="k", ms=7, label="period doubling"),
    "hopf": dict(marker="*", color="green", mec="k", ms=10, label="Hopf"),
    "grazing": dict(marker="o", color="none", mec="gray", ms=7, label="grazing (D = eps)"),
}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _k(k) -> str:
    return "sharp H" if k is None else f"k={k:g}"


def simulation_figure(run, summary, path: str | Path, window: float = 200.0) -> Path:
    """(a) R_x(t) over the last ``window`` time units, with the periods 1/f1 (solid) and
    1/f2 (dashed) marked; (b) power spectrum of R_x; (c) the path in the plane."""
    plt = _plt()
    p = run.params
    w = run.window()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6))
    sel = w.t >= w.t[-1] - window
    x = w.R[:, 0]
    drifting = summary.state in ("galloping", "translating")
    if drifting:  # show the oscillation, not the ramp
        coef = np.polyfit(w.t - w.t.mean(), x, 1)
        x = x - np.polyval(coef, w.t - w.t.mean())
    ax[0].plot(w.t[sel], x[sel], lw=0.9)
    ax[0].set_xlabel("t (time units)")
    ax[0].set_ylabel("R_x - c t (length units)" if drifting else "R_x (length units)")
    ax[0].set_title("(a) x-component of the mean field" + (" (drift removed)" if drifting else ""))
    y0 = x[sel].max()
    t0 = w.t[sel][0]
    if summary.f1:
        ax[0].plot([t0, t0 + 1.0 / summary.f1], [y0, y0], "r-", lw=3, label=f"1/f1 = {1 / summary.f1:.3g}")
    if summary.f2:
        ax[0].plot([t0, t0 + 1.0 / summary.f2], [y0, y0], "r--", lw=2, label=f"1/f2 = {1 / summary.f2:.3g}")
    if summary.f1:
        ax[0].legend(loc="lower right", fontsize=8)
    f, P = summary.freq, summary.power
    keep = (f > 0) & (f <= max(1.0, 4 * (summary.f1 or 0.25)))
    ax[1].semilogy(f[keep], P[keep] / P.max(), lw=0.8)
    for fr, pr in summary.peaks[:6]:
        if fr <= f[keep].max():
            ax[1].plot(fr, pr, "rx")
    ax[1].set_xlabel("frequency (1/time unit)")
    ax[1].set_ylabel("power of R_x (detrended, relative)")
    ax[1].set_ylim(1e-12, 2)
    ax[1].set_title("(b) power spectrum: " + (f"f1={summary.f1:.4g}" if summary.f1 else "no peak")
                    + (f", f2={summary.f2:.4g}" if summary.f2 else ", no second frequency"))
    if summary.state in ("circle", "planar"):
        ax[2].plot(w.R[:, 0], w.R[:, 1], lw=0.4)
        ax[2].set_xlabel("R_x (length)"); ax[2].set_ylabel("R_y (length)")
        ax[2].set_aspect("equal", adjustable="datalim")
        ax[2].set_title(f"(c) path in the plane: {summary.state}")
    else:
        ax[2].plot(x, w.V[:, 0], lw=0.4)
        ax[2].set_xlabel(ax[0].get_ylabel()); ax[2].set_ylabel("V_x (length/time)")
        ax[2].set_title(f"(c) phase portrait: {summary.state}")
    fig.suptitle(f"Mean field  a={p.a:g}  tau={p.tau:g}  eps={p.eps:g}  {_k(p.k)}   "
                 f"(dt={run.settings.dt:g}, t in [{w.t[0]:g}, {w.t[-1]:g}])")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def branch_figure(results: list[dict], a: float, k, path: str | Path, measure: str = "norm",
                  tau_window: tuple[float, float] | None = None) -> Path:
    """One panel per eps: ``measure`` of every family against tau, stable points blue,
    unstable red, special points marked. The y range is cut at 1.3 times the largest
    stable value (small circles approaching a translation grow without bound);
    ``tau_window`` restricts the tau axis."""
    plt = _plt()
    n = len(results)
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig, axs = plt.subplots(rows, cols, figsize=(7.5 * cols, 4.8 * rows), squeeze=False)
    styles = {"circle": "-", "line": "--", "galloping": ":"}
    for ax, res in zip(axs.ravel(), results):
        seen = set()
        top = 0.0
        for fam in res["families"]:
            pts = fam["points"]
            if not pts:
                continue
            tau = np.array([q["tau"] for q in pts])
            val = np.array([q[measure] for q in pts])
            st = np.array([q["stable"] for q in pts])
            inwin = np.ones(tau.size, bool) if tau_window is None else \
                (tau >= tau_window[0]) & (tau <= tau_window[1])
            if np.any(st & inwin):
                top = max(top, float(val[st & inwin].max()))
            ax.plot(tau, val, styles.get(fam["family"], "-"), color="0.6", lw=0.8, zorder=1)
            for good, col, lab in ((True, "tab:blue", "stable"), (False, "tab:red", "unstable")):
                m = st == good
                ax.plot(tau[m], val[m], "o", ms=2.5, color=col, zorder=2,
                        label=lab if lab not in seen else None)
                seen.add(lab)
        for sp_ in res["special_points"]:
            style = dict(SPECIAL_STYLE.get(sp_["kind"], dict(marker="x", color="k")))
            lab = style.pop("label", sp_["kind"])
            y = sp_.get(measure, sp_.get("norm", 0.0)) or 0.0
            ax.plot(sp_["tau"], y, ls="none", zorder=3, label=lab if lab not in seen else None, **style)
            seen.add(lab)
        if top > 0:
            ax.set_ylim(0.0, 1.3 * top)
        if tau_window is not None:
            ax.set_xlim(*tau_window)
        ax.set_xlabel("tau (time units)")
        ax.set_ylabel("orbit norm  ||(R - <R>, V)||_2" if measure == "norm" else f"{measure} (length)")
        ax.set_title(f"eps={res['eps']:g}: circle (solid), line (dashed), galloping (dotted)")
        ax.legend(fontsize=7, loc="best")
    for ax in axs.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(f"Periodic orbits of the mean field against the delay, a={a:g}, {_k(k)}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def locus_figure(curves: list[dict], k, path: str | Path) -> Path:
    """Torus points of circles (solid) and Hopf points of translating states (dashed,
    onset of galloping) in the (a, tau) plane, one colour per eps."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(14, 5.2))
    eps_list = sorted({c["eps"] for c in curves})
    colors = {e: plt.cm.viridis(i / max(1, len(eps_list) - 1)) for i, e in enumerate(eps_list)}
    for panel, kind, title in ((0, "torus", "torus points of circles (Neimark-Sacker)"),
                               (1, "hopf", "Hopf points of translating states (onset of galloping)")):
        used = set()
        for c in curves:
            if c["kind"] != kind or not c["points"]:
                continue
            a = [q["a"] for q in c["points"]]
            t = [q["tau"] for q in c["points"]]
            lab = f"eps={c['eps']:g}" if c["eps"] not in used else None
            used.add(c["eps"])
            ax[panel].plot(a, t, "o-" if kind == "torus" else "s--", ms=3, color=colors[c["eps"]], label=lab)
        ax[panel].set_xlabel("a (coupling, 1/time^2)")
        ax[panel].set_ylabel("tau (time units)")
        ax[panel].set_title(title)
        if used:
            ax[panel].legend(fontsize=8)
        else:
            ax[panel].text(0.5, 0.5, "none found (sharp H: no linearisation)" if kind == "hopf" else "none found",
                           ha="center", transform=ax[panel].transAxes)
    fig.suptitle(f"Bifurcation loci of the mean field in (a, tau), {_k(k)}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
