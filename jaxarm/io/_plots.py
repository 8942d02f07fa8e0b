"""Figures: the paper's Figs. 7-28 for one run, and CDFs and sensitivities of a sweep.

Each figure is a `matplotlib.figure.Figure` drawn straight to a file: no pyplot, so no
backend is chosen or changed and no global figure state is touched (a notebook's
inline backend stays as it is). matplotlib is imported when the first figure is drawn.
"""

from __future__ import annotations

import os

import numpy as np

from ..sim._metrics import UNITS
from ..variants._params import PARAMS
from ._store import atomic_write

AXES = ("X", "Y", "Z")


def figure(**kwargs):
    """A new `matplotlib.figure.Figure`, not registered with pyplot."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def subplots(*args, figsize=None, **kwargs):
    """(figure, axes) as `plt.subplots` gives them, on a `figure()`."""
    fig = figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def save(fig, path: str) -> str:
    """Writes `fig` to `path` atomically (a kill mid-write leaves no broken file)."""
    fig.tight_layout()
    kind = os.path.splitext(path)[1].lstrip(".") or "png"
    return atomic_write(path, lambda f: fig.savefig(f, dpi=110, format=kind))


def trajectory_3d(records, title: str, path: str) -> str:
    """Desired path and end-effector trajectory in 3-D (Figs. 7, 13-15, 23)."""
    fig = figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    desired, actual = np.asarray(records.desired), np.asarray(records.position)
    ax.plot(*desired.T, "k--", lw=1.2, label="desired")
    ax.plot(*actual.T, "r", lw=0.9, label="actual")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_zlabel("Z (m)")
    ax.set_title(title)
    ax.legend()
    return save(fig, path)


def errors(runs: dict, title: str, path: str, window=None) -> str:
    """X, Y, Z position errors and the total error norm (Figs. 8-11, 16-19, 24-27).

    Args:
        runs: label -> Records; several labels are overlaid.
        title: figure title.
        path: PNG path.
        window: optional (t0, t1) time range to show.
    """
    fig, axes = subplots(4, 1, figsize=(8, 9), sharex=True)
    for label, rec in runs.items():
        t = np.asarray(rec.time)
        e = np.asarray(rec.position) - np.asarray(rec.desired)
        keep = slice(None) if window is None else (t >= window[0]) & (t <= window[1])
        t, e = t[keep], e[keep]  # so the y axes scale to what is shown
        for i in range(3):
            axes[i].plot(t, e[:, i], lw=0.8, label=label)
        axes[3].plot(t, np.linalg.norm(e, axis=1), lw=0.8, label=label)
    for i, name in enumerate(AXES):
        axes[i].set_ylabel(f"e_{name.lower()} (m)")
    axes[3].set_ylabel("‖e‖ (m)")
    axes[3].set_xlabel("t (s)")
    if window is not None:
        axes[3].set_xlim(*window)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    return save(fig, path)


def torques(runs: dict, title: str, path: str) -> str:
    """The six joint torques against time; several labelled `Records` overlaid."""
    fig, axes = subplots(3, 2, figsize=(10, 7), sharex=True)
    for label, rec in runs.items():
        t, tau = np.asarray(rec.time), np.asarray(rec.tau)
        for j, ax in enumerate(axes.flat):
            ax.plot(t, tau[:, j], lw=0.8, label=label)
    for j, ax in enumerate(axes.flat):
        ax.set_ylabel(f"τ_{j + 1} (N m)")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    return save(fig, path)


def force(rec, title: str, path: str) -> str:
    """External force and its estimate, per component (Figs. 12, 20-22, 28)."""
    fig, axes = subplots(3, 1, figsize=(8, 7), sharex=True)
    t = np.asarray(rec.time)
    f, fh = np.asarray(rec.f_ext), np.asarray(rec.f_hat)
    for i, name in enumerate(AXES):
        axes[i].plot(t, f[:, i], "k", lw=1.0, label=f"F_{name.lower()}")
        axes[i].plot(t, fh[:, i], "r", lw=0.8, label=f"estimate of F_{name.lower()}")
        axes[i].set_ylabel("N")
        axes[i].grid(alpha=0.3)
        axes[i].legend(loc="upper right", fontsize=8)
    axes[2].set_xlabel("t (s)")
    axes[0].set_title(title)
    return save(fig, path)


def case_figures(records_by_case: dict, names: dict, out_dir: str) -> list[str]:
    """All figures of a reproduction: per case, and cases 2-4 overlaid."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for case, rec in records_by_case.items():
        name = f"case {case}: {names[case]}"
        paths.append(trajectory_3d(rec, name, os.path.join(out_dir, f"case{case}_trajectory.png")))
        paths.append(
            errors({f"case {case}": rec}, name, os.path.join(out_dir, f"case{case}_errors.png"))
        )
        paths.append(force(rec, name, os.path.join(out_dir, f"case{case}_force.png")))
    overlay = {f"case {c}": records_by_case[c] for c in (2, 3, 4) if c in records_by_case}
    if len(overlay) > 1:
        title = "cases 2-4: " + ", ".join(f"{c}" for c in overlay)
        paths.append(errors(overlay, title, os.path.join(out_dir, "cases234_errors.png")))
        paths.append(
            errors(
                overlay,
                title + " (40-120 s)",
                os.path.join(out_dir, "cases234_errors_zoom.png"),
                (40, 120),
            )
        )
    return paths


# -- sweeps ------------------------------------------------------------------------------


def _positive_spread(x: np.ndarray) -> bool:
    return len(x) > 1 and np.all(x > 0) and x.max() > 20 * x.min()


def plot_cdfs(table: dict, controllers, out_dir: str) -> list[str]:
    """cdf_E_t.png and cdf_E_f.png: per controller, the CDF over the runs that did not diverge."""
    paths = []
    for column in ("E_t", "E_f"):
        fig, ax = subplots(figsize=(6.5, 4.2))
        values = []
        for c in controllers:
            mine = (table["controller"] == c) & ~table["diverged"]
            x = np.sort(np.asarray(table[column], float)[mine])
            lost = int(((table["controller"] == c) & table["diverged"]).sum())
            if len(x):
                fraction = np.arange(len(x) + 1) / len(x)
                ax.step(np.concatenate([x[:1], x]), fraction, where="post",
                        label=f"case {c} ({lost} diverged)")  # fmt: skip
                values.append(x)
        if values and _positive_spread(np.concatenate(values)):
            ax.set_xscale("log")
        unit = UNITS[column]
        ax.set_xlabel(f"{column} ({unit})")
        ax.set_ylabel("fraction of variants")
        ax.set_title(f"CDF of {column} (diverged runs left out)")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        paths.append(save(fig, os.path.join(out_dir, f"cdf_{column}.png")))
    return paths


def plot_sensitivity(table: dict, params, controllers, out_dir: str) -> list[str]:
    """sensitivity.png: E_t against each parameter that varies, one colour per controller."""
    varied = [p for p in params if len(np.unique(table[p])) > 1]
    if not varied:
        return []
    cols = min(3, len(varied))
    rows = -(-len(varied) // cols)
    fig, axes = subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    ok = ~np.asarray(table["diverged"], bool)
    e_t = np.asarray(table["E_t"], float)
    for ax, name in zip(axes.flat, varied, strict=False):
        for c in controllers:
            mine = ok & (table["controller"] == c)
            ax.scatter(table[name][mine], e_t[mine], s=6, alpha=0.6, label=f"case {c}")
        unit = PARAMS[name].unit
        ax.set_xlabel(f"{name} ({unit})" if unit else name)
        ax.set_ylabel("E_t (m)")
        if _positive_spread(e_t[ok]):
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(varied) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7, markerscale=2)
    fig.suptitle(f"E_t against each parameter ({int((~ok).sum())} diverged runs left out)")
    return [save(fig, os.path.join(out_dir, "sensitivity.png"))]
