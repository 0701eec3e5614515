"""A PNG of every servo's commanded and simulated position over a take (matplotlib, no display)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_servos(history, names: dict[int, str], path, t0_ns: int | None = None) -> Path:
    """history: (t_ns, channel, commanded, position) rows in quarter-µs, as sim/maestro_box.py records them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = np.array([(t, ch, c, p) for t, ch, c, p in history if ch in names], dtype=float)
    channels = sorted(names)
    fig, axes = plt.subplots(len(channels), 1, figsize=(10, 1.5 * len(channels) + 0.6), sharex=True, squeeze=False)
    start = t0_ns if t0_ns is not None else (rows[:, 0].min() if len(rows) else 0.0)
    for ax, ch in zip(axes[:, 0], channels):
        sel = rows[rows[:, 1] == ch] if len(rows) else rows
        t = (sel[:, 0] - start) / 1e9 if len(sel) else []
        if len(sel):
            ax.step(t, sel[:, 2] / 4.0, where="post", color="#c44", lw=1.0, label="commanded")
            ax.plot(t, sel[:, 3] / 4.0, color="#36c", lw=1.2, label="simulated")
        ax.set_ylabel(f"{names[ch]}\nµs", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("seconds into the take")
    fig.suptitle("servo positions: commanded by fas-control, simulated by the Maestro twin", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
