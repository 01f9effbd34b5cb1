"""Figures in the style of the paper's: trajectories with the path images' poses (Figs. 13, 17,
21-23) and pose components against iterations with the interest-set switches (Figs. 14, 16, 18)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def projection(points: np.ndarray) -> tuple:
    """(horizontal, vertical) axes of the view from above or beside that shows the motion: the
    two scene axes along which the camera centres `points` (n, 3) spread the most; y, which
    points down in the scene as in the images, is drawn vertical when it is one of them."""
    spread = np.ptp(np.asarray(points, float).reshape(-1, 3), axis=0)
    i, j = sorted(np.argsort(-spread, kind="stable")[:2])
    return (j, i) if i == 1 else (i, j)


def _path_points(result):
    return np.array(result.path_poses)


def trajectory_axes(ax, results, scene, labels=None):
    """2-D trajectories of the camera centre over the scene's planes, path images marked
    psi_0..psi_N."""
    path = _path_points(results[0])
    centres = [path[:, :3]] + [np.array(r.trajectory)[:, 1:4] for r in results]
    i, j = projection(np.vstack(centres))
    for plane in scene.planes:
        corners = plane.corners[:, [i, j]]
        ax.fill(corners[:, 0], corners[:, 1], color="0.85", alpha=0.6, lw=0.5, ec="0.6", zorder=0)
    for k, result in enumerate(results):
        traj = np.array(result.trajectory)
        label = labels[k] if labels else f"{result.method} ({result.path_length:.2f} m)"
        ax.plot(traj[:, 1 + i], traj[:, 1 + j], lw=1.8, label=label)
    ax.plot(path[:, i], path[:, j], "k+", ms=10, mew=1.5)
    for n, p in enumerate(path):
        ax.annotate(
            f"$\\psi_{{{n}}}$", (p[i], p[j]), textcoords="offset points", xytext=(5, 5), fontsize=9
        )
    ax.set_xlabel(f"{'xyz'[i]} (m)")
    ax.set_ylabel(f"{'xyz'[j]} (m)")
    ax.set_aspect("equal", adjustable="datalim")
    if j == 1:
        ax.invert_yaxis()  # the scene's y points down, as in the images
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def components_axes(ax_t, ax_r, result):
    """tx, ty, tz and rx, ry, rz against iterations; vertical lines at interest-set switches and
    crosses at the pose of psi_{i+1} just before each switch."""
    traj = np.array(result.trajectory)
    it = np.arange(len(traj))
    path = _path_points(result)
    for c, name in enumerate("xyz"):
        ax_t.plot(it, traj[:, 1 + c], label=f"t{name}")
        ax_r.plot(it, np.degrees(traj[:, 4 + c]), label=f"r{name}")
    for n, s in enumerate(result.interest_set_switches):
        for ax in (ax_t, ax_r):
            ax.axvline(s, color="0.6", lw=0.8, ls="--")
        if n + 1 < len(path) and s > 0:
            ax_t.plot([s] * 3, path[n + 1, :3], "kx", ms=6)
            ax_r.plot([s] * 3, np.degrees(path[n + 1, 3:]), "kx", ms=6)
    ax_t.set_ylabel("translation (m)")
    ax_r.set_ylabel("rotation (deg)")
    ax_r.set_xlabel("iteration")
    for ax in (ax_t, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")


def plot_run(result, scene, path):
    """One run: trajectory beside its pose components."""
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1)
    trajectory_axes(ax, [result], scene)
    ax.set_title(
        f"{result.scenario}, {result.method}: {'success' if result.success else result.end_state}"
    )
    ax_t, ax_r = fig.add_subplot(2, 2, 2), fig.add_subplot(2, 2, 4)
    components_axes(ax_t, ax_r, result)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_comparison(results, scene, path, title, labels=None):
    """Several runs on one trajectory plot (Fig. 22: three methods; Fig. 23: exp4 vs
    exp4-rotated)."""
    fig, ax = plt.subplots(figsize=(7, 6))
    trajectory_axes(ax, results, scene, labels)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
