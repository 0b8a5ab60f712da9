"""PNG figures of the experiments, drawn like the thesis's (Fig. 6-1 ... 6-4), with matplotlib (Agg, no display)."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402
from scipy import stats  # noqa: E402


def response(result: dict, out: Path) -> list[Path]:
    """Fig. 6-1 (desired and actual wheel angles) and Fig. 6-2 (desired and actual paths)."""
    t, want, got = result["t"], result["wheel_desired"], result["wheel_actual"]
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, w, name in zip(axes, (0, 1), ("left", "right"), strict=True):
        ax.plot(t, want[:, w], "--", label="desired")
        ax.plot(t, got[:, w], label="actual")
        ax.set_ylabel(f"{name} wheel angle (rad)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right")
    axes[0].set_title(f"Dynamic response of the wheels ({result['scheme']} scheme), cf. thesis Fig. 6-1")
    axes[1].set_xlabel("time since the command (s)")
    wheels = out / "wheel_response.png"
    fig.tight_layout()
    fig.savefig(wheels, dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(result["path_desired"][:, 0], result["path_desired"][:, 1], "--", label="desired path")
    ax.plot(result["pose_true"][:, 0], result["pose_true"][:, 1], label="actual (ground truth)")
    ax.plot(result["pose_onboard"][:, 0], result["pose_onboard"][:, 1], ":", label="on-board estimate")
    ax.plot(*result["path_desired"][-1, :2], "k+", markersize=12, label="target")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title(f"Desired and actual paths ({result['scheme']}), cf. Fig. 6-2\nfinal error "
                 f"{result['final_error_external_m'] * 100:.1f} cm (on-board {result['final_error_onboard_m'] * 100:.1f} cm)")
    paths = out / "paths.png"
    fig.tight_layout()
    fig.savefig(paths, dpi=120)
    plt.close(fig)
    return [wheels, paths]


def _ellipses(ax, err_cm: np.ndarray, color) -> None:
    """Equal-density ellipses of the fitted bivariate normal at 1, 2 and 3 sigma."""
    mu, cov = err_cm.mean(axis=0), np.cov(err_cm.T)
    evals, evecs = np.linalg.eigh(cov)
    angle = math.degrees(math.atan2(evecs[1, 1], evecs[0, 1]))
    for k in (1, 2, 3):
        ax.add_patch(Ellipse(mu, 2 * k * math.sqrt(evals[1]), 2 * k * math.sqrt(max(evals[0], 0.0)), angle=angle,
                             fill=False, color=color, alpha=0.8 - 0.2 * k,
                             label="bivariate normal fit: 1, 2, 3 sigma" if k == 1 else None))


def repeat(scheme: str, errors: dict, figures: dict, out: Path) -> list[Path]:
    """Fig. 6-3 (final positions with the bivariate normal's ellipses) and Fig. 6-4 (Gamma fits of the magnitudes)."""
    ext, onb = errors["external"] * 100, errors["onboard"] * 100
    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.scatter(ext[:, 0], ext[:, 1], s=10, label="external (true final position)")
    ax.scatter(onb[:, 0], onb[:, 1], s=10, marker="x", label="on-board (dead reckoning)")
    _ellipses(ax, ext, "C0")
    ax.plot(0, 0, "k+", markersize=14, label="target (zero error)")
    heading = math.radians(figures["final_heading_deg"])
    r = np.abs(ext).max() * 1.1
    ax.plot([-r * math.cos(heading), r * math.cos(heading)], [-r * math.sin(heading), r * math.sin(heading)], "k:",
            label=f"path's final heading ({figures['final_heading_deg']:.0f} deg)")
    ax.set_aspect("equal")
    ax.set_xlabel("error x (cm)")
    ax.set_ylabel("error y (cm)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{len(ext)} repeats, {scheme} scheme, cf. Fig. 6-3\nrho {figures['rho']:.2f}, "
                 f"major axis {figures['major_axis_deg']:.0f} deg")
    scatter = out / f"final_positions_{scheme}.png"
    fig.tight_layout()
    fig.savefig(scatter, dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for side, data, color in (("onboard", onb, "C1"), ("external", ext, "C0")):
        mags = np.hypot(data[:, 0], data[:, 1])
        ax.hist(mags, bins=20, density=True, alpha=0.35, color=color, label=f"{side} errors")
        g = figures[side]
        if math.isfinite(g["gamma_shape"]):
            x = np.linspace(0, mags.max() * 1.3, 300)
            scale = g["mean_m"] * 100 / g["gamma_shape"]
            ax.plot(x, stats.gamma.pdf(x, g["gamma_shape"], scale=scale), color=color,
                    label=f"Gamma fit: mean {g['mean_m'] * 100:.1f} cm, r {g['gamma_shape']:.1f}")
    ax.set_xlabel("error magnitude (cm)")
    ax.set_ylabel("probability density (1/cm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Distribution of the magnitude of error ({scheme}), cf. Fig. 6-4")
    hist = out / f"error_magnitudes_{scheme}.png"
    fig.tight_layout()
    fig.savefig(hist, dpi=120)
    plt.close(fig)
    return [scatter, hist]
