"""``compare.png``: measured against model over time, one panel per channel (paper
Fig. 15-20: red experimental, blue model).

matplotlib is imported inside the function only, with the non-interactive Agg backend.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hilgw.analysis.adequacy import ChannelAdequacy


def write_compare_plot(
    path: Path,
    time_s: Sequence[float] | NDArray[np.floating],
    series: Mapping[
        str, tuple[Sequence[float] | NDArray[np.floating], Sequence[float] | NDArray[np.floating]]
    ],
    *,
    results: Sequence[ChannelAdequacy] = (),
    units: Mapping[str, str] | None = None,
) -> None:
    """One panel per channel of ``series`` (name -> (measured, simulated) on ``time_s``),
    titled with its C_T when ``results`` has it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seconds = np.asarray(time_s, dtype=np.float64)
    long_run = seconds.size > 0 and float(np.nanmax(seconds)) > 600.0
    per_unit, time_unit = (60.0, "min") if long_run else (1.0, "s")
    by_name = {r.channel: r for r in results}
    panels = max(len(series), 1)
    fig, axes = plt.subplots(
        panels, 1, figsize=(10, 2.9 * panels), sharex=True, constrained_layout=True, squeeze=False
    )
    for ax, (name, (measured, simulated)) in zip(axes[:, 0], series.items(), strict=False):
        x = seconds / per_unit
        ax.plot(
            x, np.asarray(measured, dtype=np.float64), color="tab:red", lw=1.1, label="measured"
        )
        ax.plot(x, np.asarray(simulated, dtype=np.float64), color="tab:blue", lw=1.0, label="model")
        unit = (units or {}).get(name, "")
        ax.set_ylabel(f"{name}, {unit}" if unit else name)
        result = by_name.get(name)
        if result is not None:
            ax.set_title(
                f"{name}: C_T {100.0 * result.theil_u:.3f} %, on deviations "
                f"{100.0 * result.deviation_theil_u:.2f} %, n = {result.n_samples}",
                fontsize=9,
            )
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel(f"time, {time_unit}")
    fig.savefig(path, dpi=110)
    plt.close(fig)
