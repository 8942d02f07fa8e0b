"""Figures in the manner of the paper's Figs. 7-28 (matplotlib, Agg backend)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXES = ("X", "Y", "Z")


def _save(fig, path: str) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trajectory_3d(records, title: str, path: str) -> str:
    """Desired path and end-effector trajectory in 3-D (Figs. 7, 13-15, 23)."""
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    desired, actual = np.asarray(records.desired), np.asarray(records.position)
    ax.plot(*desired.T, "k--", lw=1.2, label="desired")
    ax.plot(*actual.T, "r", lw=0.9, label="actual")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_zlabel("Z (m)")
    ax.set_title(title)
    ax.legend()
    return _save(fig, path)


def errors(runs: dict, title: str, path: str, window=None) -> str:
    """X, Y, Z position errors and the total error norm (Figs. 8-11, 16-19, 24-27).

    Args:
        runs: label -> Records; several labels are overlaid.
        title: figure title.
        path: PNG path.
        window: optional (t0, t1) time range to show.
    """
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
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
    return _save(fig, path)


def force(rec, title: str, path: str) -> str:
    """External force and its estimate, per component (Figs. 12, 20-22, 28)."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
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
    return _save(fig, path)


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
