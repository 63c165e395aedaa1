"""``run.png``: speed and torque over time and torque against speed (paper Fig. 9-11).

matplotlib is imported here only, with the non-interactive Agg backend, so no other
code path pays for it.
"""

from __future__ import annotations

from pathlib import Path

from hilgw.runtime.offline import RunRecord


def write_plot(record: RunRecord, path: Path) -> None:
    """Three panels: n_FR and its setpoint over time, torque over time, torque vs speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    minutes = [t / 60.0 for t in record.column("time_s")]
    speed = record.column("n_fr_rpm")
    torque = record.column("torque_knm")
    fig, axes = plt.subplots(3, 1, figsize=(10, 11), constrained_layout=True)
    ax_speed, ax_torque, ax_map = axes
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
                    [window.start_s / 60.0, window.end_s / 60.0],
                    *band,
                    color="tab:green",
                    alpha=0.12,
                    lw=0,
                )
    ax_speed.set(ylabel="speed, rpm", title=f"{record.timeline_name} ({record.ambient_c:g} °C)")
    ax_torque.set(ylabel="torque, kN·m", xlabel="time, min")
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
