"""matplotlib helpers the suites share: one look, the machine and date in every title."""
from __future__ import annotations

import numpy as np

COLORS = {"naive": "0.45", "grid": "C0", "kd-shallow": "C1", "kd-deep": "C2", "hybrid-mm": "C4",
          "hybrid-pc": "C3", "auto": "k", "cycles": "C5", "warp": "C3"}


def pyplot():
    """matplotlib's pyplot on the Agg backend, or None where matplotlib is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def save(fig, path, fields, title: str):
    plt = pyplot()
    where = fields["card"] if fields["card"] != "none" else f"{fields['cpu']} ({fields['cores']} cores)"
    fig.suptitle(f"{title} — {where}, {fields['date'][:10]}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}", flush=True)
    return path


def grouped_bars(ax, groups: list[str], series: dict[str, list[float]], log: bool = False, ylabel: str = ""):
    """One group of bars per entry of ``groups``, one bar per series (a method) in each."""
    k = max(1, len(series))
    width = 0.8 / k
    x = np.arange(len(groups))
    for i, (name, vals) in enumerate(series.items()):
        vals = [np.nan if v in ("", None) else float(v) for v in vals]
        ax.bar(x + (i - (k - 1) / 2) * width, vals, width, label=name, color=COLORS.get(name))
    ax.set_xticks(x, groups, fontsize=7, rotation=20)
    if log:
        ax.set_yscale("log")
    ax.set_ylabel(ylabel, fontsize=8)
    ax.legend(fontsize=6, ncol=3)


def stacked_bars(ax, labels: list[str], parts: dict[str, list[float]], ylabel: str = ""):
    """One bar per label, stacked from ``parts`` (phase -> values per label)."""
    bottom = np.zeros(len(labels))
    for name, vals in parts.items():
        vals = np.asarray([0.0 if v in ("", None) else float(v) for v in vals])
        ax.bar(np.arange(len(labels)), vals, bottom=bottom, label=name)
        bottom += vals
    ax.set_xticks(np.arange(len(labels)), labels, fontsize=6, rotation=60, ha="right")
    ax.set_ylabel(ylabel, fontsize=8)
    ax.legend(fontsize=6)


def tone(rgba: np.ndarray, background: float = 1.0) -> np.ndarray:
    """Premultiplied linear RGBA over a grey ``background`` (1: white), sRGB-encoded, for
    looking (float [0, 1])."""
    rgb = rgba[..., :3] + background * (1.0 - rgba[..., 3:4])
    rgb = np.clip(rgb, 0.0, 1.0)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(rgb, 1 / 2.4) - 0.055)
