"""Figures for the command line. Imported only when a plot is asked for (matplotlib is heavy)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from swarm.commands.output import write_atomically
from vessel.analysis.zero_dynamics import SOURCE_LABELS, Sweep

_CLASS_COLOURS = {"unstable": "#d62728", "underdamped": "#ff7f0e", "critical": "#2ca02c",
                  "overdamped": "#1f77b4", "singular": "#7f7f7f"}


def plot_root_locus(result: Sweep, path: str | Path) -> None:
    """Root locus in the manner of the paper's Figs. 5-6, and the real parts against the sweep."""
    name = "kappa = d/L" if result.variable == "kappa" else "speed u_p [m/s]"
    fixed = (f"u_p = {result.fixed_value:g} m/s" if result.variable == "kappa"
             else f"kappa = {result.fixed_value:g}")
    fig, (locus, real) = plt.subplots(1, 2, figsize=(12, 5))
    xs = [p.at for p in result.points]
    for k in range(2):
        re = [p.roots[k].real for p in result.points]
        im = [p.roots[k].imag for p in result.points]
        sc = locus.scatter(re, im, c=xs, cmap="viridis", s=8)
        real.scatter(xs, re, c=[_CLASS_COLOURS[p.classification] for p in result.points], s=6)
    fig.colorbar(sc, ax=locus, label=name)
    locus.axvline(0.0, color="k", lw=0.8)
    locus.axhline(0.0, color="k", lw=0.8)
    locus.set_xlabel("Re(p) [1/s]")
    locus.set_ylabel("Im(p) [1/s]")
    locus.set_title(f"Roots of the zero dynamics, {fixed}")
    # Near the singular kappa a root runs off to infinity: frame the part worth reading.
    locus.set_xlim(-6.0, 3.0)
    finite_im = [abs(p.roots[k].imag) for p in result.points for k in range(2)
                 if abs(p.roots[k].imag) < 1e6]
    top = max([*finite_im, 0.5]) * 1.1
    locus.set_ylim(-top, top)
    real.axhline(0.0, color="k", lw=0.8)
    for k, b in enumerate(result.boundaries):
        real.axvline(b.at, color="k", ls="--", lw=0.8)
        real.annotate(f"{b.at:.2f}: {b.from_class} -> {b.to_class}", (b.at, 0.0),
                      textcoords="offset points", xytext=(4, 10 + 24 * k), fontsize=8)
    for s in result.singular_at:
        real.axvline(s, color=_CLASS_COLOURS["singular"], ls=":", lw=1.0)
    real.set_xlabel(name)
    real.set_ylabel("Re(p) [1/s] (colour: class)")
    real.set_ylim(-10, 5)
    real.set_title("Real parts; red unstable, orange underdamped, blue overdamped")
    fig.suptitle(f"Coefficients: {SOURCE_LABELS[result.source]}", fontsize=11)
    fig.tight_layout()
    write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
