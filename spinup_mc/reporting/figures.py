"""The report's figures: each a function of plain arrays that saves one PNG, drawn in the figure
process (``plotting.draw``). This module imports NumPy, Matplotlib and ``plotting`` only, never the
package or ``model``: the figure process loads it without JAX (``plotting._SERVE``), and what it is
sent is what a figure shows (counts, a sample of the cases, projected points), not the run's objects.
"""

import numpy as np

from .plotting import pyplot


def figure(size, ncols=1, margins=(0.75, 0.5, 0.15, 0.35), gap=None):
    """``(plt, fig, axes)``: ``ncols`` panels on a figure of ``size`` (in), its ``margins`` (left, bottom,
    right, top) and the ``gap`` between panels (default: the left margin) set in inches. Fixed margins,
    not ``tight_layout``: that draws the figure once more to measure its labels, and was half of a
    report's time in figures."""
    plt = pyplot()
    (width, height), (left, bottom, right, top) = size, margins
    gap = left if gap is None else gap
    fig, axes = plt.subplots(1, ncols, figsize=size)
    fig.subplots_adjust(
        left=left / width,
        bottom=bottom / height,
        right=1 - right / width,
        top=1 - top / height,
        wspace=gap * ncols / (width - left - right - (ncols - 1) * gap),  # the gap over a panel's width
    )
    return plt, fig, axes


def _ellipse(mean, cov, k):
    """Points of the ellipse at Mahalanobis distance k (k = 1: "1-sigma")."""
    vals, vecs = np.linalg.eigh(cov)
    a = np.linspace(0, 2 * np.pi, 200)
    circle = np.stack([np.cos(a), np.sin(a)])
    return mean[:, None] + k * vecs @ (np.sqrt(np.clip(vals, 0, None))[:, None] * circle)


def h_direction(path, hx, hy, mean, cov, linear=None):
    """The kept cases (none for retention.rows=none) and the ellipses of every case's moments."""
    plt, fig, ax = figure((5.5, 5))
    if hx is not None:
        ax.plot(hx * 1e3, hy * 1e3, ".", ms=2, alpha=0.4, label="cases")
    for k, style in ((1, "-"), (3, "--")):
        e = _ellipse(mean, cov, k) * 1e3
        ax.plot(e[0], e[1], style, color="C3", label=f"{k}-sigma ellipse")
    if linear is not None:  # (mean, cov) of the linear covariance analysis
        e = _ellipse(*linear, 3) * 1e3
        ax.plot(e[0], e[1], ":", color="k", label="3-sigma ellipse, linear covariance")
    ax.set(
        xlabel="hx (mrad, inertial)",
        ylabel="hy (mrad, inertial)",
        title="Final H direction (inertial transverse components)",
    )
    ax.axis("equal")
    ax.legend(fontsize=8, loc="upper right")  # (not "best": it tests every place against every point)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def histogram(path, counts, edges, label, title):
    plt, fig, ax = figure((5.5, 3.5))
    ax.stairs(counts, edges, fill=True)  # one artist, not 60 bars
    ax.set(xlabel=label, ylabel="cases", title=title)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def convergence(path, n, std):
    plt, fig, ax = figure((5.5, 3.5))
    ax.semilogx(n, std * 1e3, ".-" if len(n) < 50 else "-")
    ax.set(
        xlabel="number of cases n (in case-id order)",
        ylabel="std of h_angle (mrad)",
        title="Convergence: running std of h_angle",
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)


def sky(path, paths, ends, start, circles):
    """``sky.png``: the whole turn, and the end about the target with the requirements' circles. In the
    projection about the target (``sky``), deg: ``paths`` the ``(x, y)`` of the nominal (first) and of the
    kept cases, ``ends`` that of every kept case's end H or None, ``start`` the nominal's start;
    ``circles``: (requirement name, h_error max in rad)."""
    plt, fig, axes = figure((10, 4.8), 2)
    ring = np.linspace(0, 2 * np.pi, 200)
    x0, y0 = start
    for ax, zoom in zip(axes, (False, True)):
        for i, (x, y) in enumerate(paths):
            if i == 0:
                ax.plot(x, y, "-", color="k", lw=1.2, zorder=3, label="nominal")
            else:
                ax.plot(x, y, "-", color="C0", lw=0.5, alpha=0.5, label="kept cases" if i == 1 else None)
        if ends is not None and zoom:
            ax.plot(*ends, ".", ms=2, color="C1", alpha=0.4, label="end H, kept cases")
        for k, (name, radius) in enumerate(circles):
            r = np.rad2deg(radius)
            ax.plot(
                r * np.cos(ring), r * np.sin(ring), "--", color=f"C{3 + k}", label=f"{name}: h_error <= {r:.3g} deg"
            )
        ax.plot(0, 0, "x", color="C3", ms=9, mew=2, label="target")
        ax.plot(x0, y0, "o", color="k", ms=5, label="start H (nominal)")
        if zoom:
            r = np.rad2deg(max([radius for _, radius in circles], default=0.0))
            if ends is not None:
                r = max(r, float(np.max(np.hypot(*ends))))
            title = "About the target"
        else:
            r, title = float(np.hypot(x0, y0)), "The turn of H"
        ax.set(xlim=(-1.15 * r, 1.15 * r), ylim=(-1.15 * r, 1.15 * r), title=title)
        ax.set(xlabel="deg, in the plane of the target and the reference", ylabel="deg, normal to it")
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="upper right")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def budget(path, panels, longest):
    """``budget.png``: a panel per output, ``(name, method, sources, variance fractions)``; ``longest``: the
    letters of the longest source name (the labels' room: 7 pt, about 0.06 in a letter)."""
    left = 0.2 + 0.06 * longest
    plt, fig, axes = figure((3.2 * len(panels) + left, 3.6), len(panels), margins=(left, 0.5, 0.15, 0.3))
    for ax, (name, method, sources, fractions) in zip(np.atleast_1d(axes), panels):
        ax.barh(sources, fractions, color="C0" if method == "linear" else "C1")
        ax.set(title=f"{name} ({method})", xlabel="variance fraction")
        ax.invert_yaxis()
        ax.tick_params(axis="y", labelsize=7)
    fig.savefig(path, dpi=100)
    plt.close(fig)
