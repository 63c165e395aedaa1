"""``run.png``: speed and torque over time and torque against speed (paper Fig. 9-11),
with every fault's window shaded and the measured channels a scenario names beside them.

matplotlib is imported here only, with the non-interactive Agg backend, so no other
code path pays for it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from hilgw.scenarios.injector import FaultWindow
from hilgw.scenarios.record import RunRecord

MAX_CHANNEL_LINES = 8


def write_plot(record: RunRecord, path: Path, faults: Sequence[FaultWindow] = ()) -> None:
    """n_FR and its setpoint over time, torque over time, torque vs speed, and (when a
    scenario names any) its measured channels; fault windows are shaded in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    seconds = record.column("time_s")
    per_unit, unit = (60.0, "min") if seconds and seconds[-1] > 600.0 else (1.0, "s")
    minutes = [t / per_unit for t in seconds]
    speed = record.column("n_fr_rpm")
    torque = record.column("torque_knm")
    channels = [c for c in record.columns if c.startswith("scp.")][:MAX_CHANNEL_LINES]
    panels = 4 if channels else 3
    fig, axes = plt.subplots(panels, 1, figsize=(10, 3.7 * panels), constrained_layout=True)
    ax_speed, ax_torque, ax_map = axes[:3]
    if channels:
        ax_channels = axes[3]
        for name in channels:
            ax_channels.plot(minutes, record.column(name), lw=0.9, label=name[len("scp.") :])
        ax_channels.set(
            ylabel="measured", xlabel=f"time, {unit}", title="channels the scenario names"
        )
    end_min = minutes[-1] if minutes else 0.0
    time_axes = [ax_speed, ax_torque, *([axes[3]] if channels else [])]
    for k, fault in enumerate(faults):
        stop = end_min if fault.end_s is None else fault.end_s / per_unit
        for ax in time_axes:
            ax.axvspan(
                fault.start_s / per_unit,
                stop,
                color="tab:red",
                alpha=0.15,
                lw=0,
                label=f"fault {fault.fault_id}" if ax is ax_speed and k < 6 else None,
            )
    ax_speed.plot(minutes, speed, label="n_FR (free turbine)", lw=1.2)
    ax_speed.plot(minutes, record.column("n_fr_set_rpm"), "--", label="speed setpoint", lw=0.9)
    ax_speed.plot(minutes, record.column("n_t_rpm"), label="n_T (gas generator)", lw=0.9)
    ax_torque.plot(minutes, torque, label="torque", lw=1.2, color="tab:red")
    ax_map.plot(speed, torque, lw=0.6, color="0.6", label="trajectory")
    for window in record.windows:
        if window.speed_rpm and window.torque_knm:
            lo_n, hi_n = window.speed_rpm
            lo_m, hi_m = window.torque_knm
            ax_map.add_patch(
                Rectangle((lo_n, lo_m), hi_n - lo_n, hi_m - lo_m, fill=False, ec="tab:green")
            )
            ax_map.annotate(window.name, (lo_n, hi_m), fontsize=7, va="bottom")
            for ax, band in ((ax_speed, window.speed_rpm), (ax_torque, window.torque_knm)):
                ax.fill_between(
                    [window.start_s / per_unit, window.end_s / per_unit],
                    *band,
                    color="tab:green",
                    alpha=0.12,
                    lw=0,
                )
    ax_speed.set(ylabel="speed, rpm", title=f"{record.timeline_name} ({record.ambient_c:g} °C)")
    ax_torque.set(ylabel="torque, kN·m", xlabel=f"time, {unit}")
    ax_map.set(
        xlabel="free-turbine speed, rpm",
        ylabel="torque, kN·m",
        title="torque against speed in the test modes (bands: green)",
    )
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
