"""Runtime settings of a profile: the cycle, the time mode, the controller watchdog."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hilgw.schema import PositiveFloat, StrictModel


class RuntimeParams(StrictModel):
    """How the gateway runs."""

    cycle_s: PositiveFloat = Field(0.001, description="runtime cycle (1 kHz)")
    plant_step_s: PositiveFloat = Field(
        0.001, description="plant solver step in live runs (a command acts within a cycle)"
    )
    time_mode: Literal["realtime", "fast", "lockstep"] = "realtime"
    watchdog_reaction: Literal["hold", "idle", "trip"] = Field(
        "trip",
        description="when the controller's heartbeat stops: keep the last commands, "
        "ramp the engine to idle (brake holds speed), or trip (fuel off, brake to standstill)",
    )
    idle_power_kw: PositiveFloat = Field(1000.0, description="engine power of 'idle'")
    status_line_s: PositiveFloat = Field(0.5, description="period of the live status line")
    realtime_priority: int | None = Field(
        None,
        ge=1,
        le=99,
        description="SCHED_FIFO priority of the cycle thread in real time (needs CAP_SYS_NICE "
        "or LimitRTPRIO); none: the normal scheduler",
    )
    cycle_cpu: int | None = Field(
        None,
        ge=0,
        description="CPU the cycle thread runs on alone in real time; the gateway's other "
        "threads and server processes move to the remaining CPUs; none: no placement",
    )
