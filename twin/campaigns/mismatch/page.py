"""The model-error campaign's histogram (``mismatch.png``): per controller, the draws'
figure (D against the parts' true edges, or D on the path) with the exact model's."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

__all__ = ["mismatch_histogram"]

_LABEL = {
    "D_part_max_mm": "D_part max [mm]: the tool against the parts' true edges",
    "D_max_mm": "D max [mm]: the tool against the path",
}


def mismatch_histogram(data: dict, path: Path) -> Path:
    """``data``: mismatch.json's contents. One panel a controller."""
    controllers = data["controllers"]
    fig, axes = plt.subplots(
        len(controllers), 1, figsize=(7.5, 2.6 * len(controllers) + 0.6), squeeze=False
    )
    every = [v for c in controllers.values() for v in c["values"]]
    exacts = [c["exact"] for c in controllers.values() if c["exact"] is not None]
    lo, hi = min(every + exacts, default=0.0), max(every + exacts, default=1.0)
    bins = 20 if hi > lo else 1
    for ax, (name, c) in zip(axes[:, 0], controllers.items(), strict=True):
        ax.hist(c["values"], bins=bins, range=(lo, hi) if hi > lo else None, color="#4c72b0")
        if c["exact"] is not None:
            ax.axvline(c["exact"], color="#c44e52", lw=2, label=f"exact model {c['exact']:.3f}")
        if c["worst"] is not None:
            ax.axvline(c["worst"], color="#333333", ls="--", lw=1,
                       label=f"worst {c['worst']:.3f} (seed {c['worst_seed']})")  # fmt: skip
        failed = f", {len(c['not_completed'])} not completed" if c["not_completed"] else ""
        ax.set_title(f"{name}: {c['draws']} draws{failed}", fontsize=10)
        ax.set_ylabel("draws")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel(_LABEL.get(data["figure"], data["figure"]))
    fig.suptitle(f"{Path(data['scene']).name}: the twin's bodies off what its controllers are told")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
