"""Fig. 4 / Figs. 7-8 style plot: prior, posterior with its 3-sigma band, observations and truth in the cable frame."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from auvsim.routes import PriorMap
from auvsim.types import CableObservation, Posterior


def plot_posterior(
    out_png: str | Path,
    prior: PriorMap,
    posterior: Posterior,
    observations: Sequence[CableObservation] | None = None,
    truth_xy_enu: np.ndarray | None = None,
    auv_track_enu: np.ndarray | None = None,
    buried_mask: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Draw the prior (blue, 3-sigma), the posterior (green, 3-sigma absolute; dashed: relative bound),
    observations (purple crosses), the AUV track (purple) and the truth (black; buried orange).

    `buried_mask` is a boolean per truth point. All ENU inputs are drawn in `prior.frame`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = prior.frame
    fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    pc = fr.to_cable(prior.points_enu_m)
    order = np.argsort(pc[:, 0])
    pa, pn, ps = pc[order, 0], pc[order, 1], 3.0 * np.asarray(prior.sigma_m)[order]
    ax.fill_between(pa, pn - ps, pn + ps, color="tab:blue", alpha=0.12, lw=0)
    ax.plot(pa, pn, color="tab:blue", lw=1.2, label="prior (3$\\sigma$)")
    a, m = posterior.along_m, posterior.normal_mean_m
    s3 = 3.0 * posterior.normal_sigma_m
    ax.fill_between(a, m - s3, m + s3, color="tab:green", alpha=0.25, lw=0)
    ax.plot(a, m, color="tab:green", lw=1.4, label="posterior (3$\\sigma$)")
    r3 = posterior.bound_3sigma_m
    ax.plot(a, m + r3, color="tab:green", lw=0.7, ls="--", label="relative 3$\\sigma$ bound")
    ax.plot(a, m - r3, color="tab:green", lw=0.7, ls="--")
    if truth_xy_enu is not None:
        tc = fr.to_cable(np.asarray(truth_xy_enu)[:, :2])
        if buried_mask is not None:
            bm = np.asarray(buried_mask, bool)
            ax.plot(tc[:, 0], np.where(bm, np.nan, tc[:, 1]), color="k", lw=1.0, label="truth")
            ax.plot(tc[:, 0], np.where(bm, tc[:, 1], np.nan), color="tab:orange", lw=1.6, label="truth (buried)")
        else:
            ax.plot(tc[:, 0], tc[:, 1], color="k", lw=1.0, label="truth")
    if auv_track_enu is not None:
        tr = fr.to_cable(np.asarray(auv_track_enu)[:, :2])
        ax.plot(tr[:, 0], tr[:, 1], color="tab:purple", lw=0.8, label="AUV")
    if observations:
        pts = np.concatenate([np.asarray(o.points_enu_m).reshape(-1, 2) for o in observations])
        if len(pts):
            oc = fr.to_cable(pts)
            ax.plot(oc[:, 0], oc[:, 1], "x", color="tab:purple", ms=4, label="observations")
    ax.set_xlabel("along (m)")
    ax.set_ylabel("normal (m)")
    ax.set_title(title or f"cable posterior at t = {posterior.t_s:.0f} s", fontsize=10)
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
