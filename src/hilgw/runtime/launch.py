"""Assembling a gateway from a profile and the command line's overrides."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from hilgw.endpoints.base import Endpoint
from hilgw.plant.ambient import Ambient
from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve
from hilgw.runtime.clock import LockstepClock
from hilgw.runtime.gateway import ControllerKind, Gateway

DEFAULT_SOCKETCAND_PORT = 29536


def build_gateway(
    profile_name: str | None = None,
    *,
    controller: ControllerKind = "internal",
    time_mode: str | None = None,
    can_interface: str | None = None,
    can_channel: str | None = None,
    socketcand_port: int | None = None,
    scenario: str | None = None,
    scenario_parameters: dict[str, Any] | None = None,
    ambient_c: float | None = None,
    start_speed_rpm: float | None = None,
    start_power_kw: float | None = None,
    modbus_port: int | None = None,
    realtime_priority: int | None = None,
    cycle_cpu: int | None = None,
    zenoh_listen: str | None = None,
    zenoh_connect: list[str] | None = None,
    bench_id: str | None = None,
    record_dir: str | Path | None = None,
    record_rotate_s: float | None = None,
    record_rotate_mb: float | None = None,
    max_rows: int | None = None,
) -> Gateway:
    """A gateway with the endpoints the profile enables, ready to ``run``.

    ``modbus_port`` overrides the profile's Modbus TCP port (0: any free port, -1: no
    Modbus endpoint), as ``socketcand_port`` does for the socketcand server (0: off);
    ``realtime_priority`` the profile's SCHED_FIFO priority of the cycle thread,
    ``cycle_cpu`` the CPU it runs on alone,
    ``zenoh_listen`` the Zenoh listen endpoint (``off``: no Zenoh endpoint),
    ``zenoh_connect`` endpoints it connects to (a test hall's router) and
    ``bench_id`` the bench's id in fieldbus names (two benches on one Zenoh network).
    ``max_rows`` bounds the scenario's saved rows (None: all, for runs with an end).
    ``record_dir`` records the run there (:mod:`hilgw.recording`), rotating to a new
    numbered part every ``record_rotate_s`` bench seconds or ``record_rotate_mb`` MB.
    """
    source = str(resolve(profile_name, "device_profiles", DEFAULT_PROFILE))
    profile = load_profile(source)
    if bench_id is not None:
        identity = profile.bench.model_copy(update={"id": bench_id})
        profile = profile.model_copy(update={"bench": identity})
    runtime_update = {
        key: value
        for key, value in (("realtime_priority", realtime_priority), ("cycle_cpu", cycle_cpu))
        if value is not None
    }
    if runtime_update:
        runtime = profile.runtime.model_copy(update=runtime_update)
        profile = profile.model_copy(update={"runtime": runtime})
    gateway = Gateway(profile, controller=controller, time_mode=time_mode)
    if ambient_c is not None:
        gateway.bench.set_ambient(Ambient(ambient_c, profile.ambient.pressure_kpa))
    if start_speed_rpm is not None or start_power_kw is not None:
        gateway.bench.set_steady(speed_rpm=start_speed_rpm, power_kw=start_power_kw)
    endpoints: list[Endpoint] = []
    can_params = profile.endpoints.can
    if can_params.enabled:
        from hilgw.endpoints.can.endpoint import CanEndpoint
        from hilgw.endpoints.can.setup import choose_interface

        interface, channel = choose_interface(
            can_interface or can_params.interface, can_channel or can_params.channel
        )
        on_sync = gateway.clock.grant if isinstance(gateway.clock, LockstepClock) else None
        can_endpoint = CanEndpoint(
            gateway.artifacts.can,
            gateway.acquisition.scp.values,
            interface=interface,
            channel=channel,
            bitrate=can_params.bitrate,
            on_sync=on_sync,
            stagger_s=profile.runtime.cycle_s,
        )
        endpoints.append(can_endpoint)
        port = DEFAULT_SOCKETCAND_PORT if socketcand_port is None else socketcand_port
        if port:
            from hilgw.endpoints.can.socketcand import SocketcandServer

            endpoints.append(SocketcandServer(can_endpoint, host="127.0.0.1", port=port))
    modbus_params = profile.endpoints.modbus
    if modbus_params.enabled and modbus_port != -1:
        from hilgw.endpoints.modbus.endpoint import ModbusEndpoint

        register_map = gateway.artifacts.modbus
        if modbus_port is not None:
            register_map.params = modbus_params.model_copy(update={"port": modbus_port})
        endpoints.append(
            ModbusEndpoint(register_map, gateway.acquisition.scp.values, profile.bench.name)
        )
    zenoh_params = profile.endpoints.zenoh
    if zenoh_params.enabled and zenoh_listen != "off":
        from hilgw.endpoints.zenoh.endpoint import ZenohEndpoint
        from hilgw.endpoints.zenoh.keys import bench_root

        if zenoh_listen is not None:
            zenoh_params = zenoh_params.model_copy(update={"listen": [zenoh_listen]})
        if zenoh_connect:
            zenoh_params = zenoh_params.model_copy(update={"connect": list(zenoh_connect)})
        endpoints.append(
            ZenohEndpoint(
                zenoh_params,
                bench_root(zenoh_params, profile.bench.id),
                gateway.artifacts.zenoh,
                gateway.acquisition,
                status_record=lambda: asdict(gateway.status()),
                health=gateway.health_snapshot,
                profile_json=profile.model_dump_json(),
                operator=gateway.operators,
            )
        )
    gateway.endpoints.extend(endpoints)
    if record_dir is not None:  # last: it sees what the others sent in the same cycle
        from hilgw.recording.endpoint import recorder_for
        from hilgw.recording.params import RecordParams

        params = RecordParams(
            Path(record_dir), rotate_s=record_rotate_s, rotate_mb=record_rotate_mb
        )
        gateway.endpoints.append(recorder_for(gateway, params))
    # after the endpoints: a scenario's bus faults are checked against them
    if scenario is not None and start_speed_rpm is None:
        from hilgw.scenarios.driver import ScenarioDriver
        from hilgw.scenarios.loader import load_scenario

        loaded = load_scenario(scenario, ambient_c=ambient_c, parameters=scenario_parameters)
        gateway.program = ScenarioDriver(gateway, loaded, max_rows=max_rows)
    return gateway
