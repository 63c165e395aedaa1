"""The composition root: a gateway assembled from a profile and the command line.

This module sits above everything it puts together (the runtime, the endpoint registry,
scenarios, recording), so none of those imports another to be assembled. The steps:
the profile (with the command line's overrides applied and validated by each kind's
params model), the gateway (plant, channels, protection, clock), the endpoints of every
enabled kind in the registry's order, the recorder last (it sees what the others sent in
the same cycle), then the scenario (its bus faults are checked against the endpoints).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hilgw.endpoints.registry import (
    EndpointContext,
    EndpointKind,
    EndpointOverrides,
    GatewayServices,
    endpoint_kinds,
)
from hilgw.errors import ConfigError
from hilgw.plant.ambient import Ambient
from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve
from hilgw.profile.schema import Profile
from hilgw.runtime.clock import LockstepClock
from hilgw.runtime.gateway import ControllerKind, Gateway


@dataclass(frozen=True, slots=True)
class LaunchOptions:
    """What a run asks beyond the profile, as one typed object.

    ``endpoint_options`` holds the endpoint kinds' own command-line values by their
    argparse names (``can_interface``, ``modbus_port``, ``zenoh_listen``, ``opcua_port``
    ...); each kind reads its own (:attr:`EndpointKind.overrides`), and a name no kind
    reads is refused."""

    controller: ControllerKind = "internal"
    time_mode: str | None = None
    scenario: str | None = None
    scenario_parameters: Mapping[str, Any] | None = None
    ambient_c: float | None = None
    start_speed_rpm: float | None = None
    start_power_kw: float | None = None
    realtime_priority: int | None = None
    cycle_cpu: int | None = None
    bench_id: str | None = None
    record_dir: str | Path | None = None
    record_rotate_s: float | None = None
    record_rotate_mb: float | None = None
    #: bounds the scenario's saved rows (None: all, for runs with an end)
    max_rows: int | None = None
    endpoint_options: Mapping[str, Any] = field(default_factory=dict)


def endpoint_option_names(kinds: tuple[EndpointKind[Any], ...] | None = None) -> set[str]:
    """The argparse names of every kind's command-line options."""
    parser = argparse.ArgumentParser(add_help=False)
    for kind in kinds or endpoint_kinds():
        if kind.add_options is not None:
            kind.add_options(parser)
    return {action.dest for action in parser._actions}


def _endpoint_overrides(options: Mapping[str, Any]) -> dict[str, EndpointOverrides]:
    unknown = set(options) - endpoint_option_names()
    if unknown:
        raise ConfigError(f"no endpoint kind reads the option(s) {', '.join(sorted(unknown))}")
    namespace = argparse.Namespace(**options)
    return {
        kind.name: kind.overrides(namespace)
        for kind in endpoint_kinds()
        if kind.overrides is not None
    }


def apply_overrides(profile: Profile, options: LaunchOptions) -> Profile:
    """The profile with the run's overrides, every changed section validated again."""
    update: dict[str, Any] = {}
    if options.bench_id is not None:
        update["bench"] = profile.bench.model_copy(update={"id": options.bench_id})
    runtime_update = {
        key: value
        for key, value in (
            ("realtime_priority", options.realtime_priority),
            ("cycle_cpu", options.cycle_cpu),
        )
        if value is not None
    }
    if runtime_update:
        update["runtime"] = profile.runtime.model_copy(update=runtime_update)
    sections: dict[str, Any] = {}
    for name, overrides in _endpoint_overrides(options.endpoint_options).items():
        if overrides.params:
            params = profile.endpoints.of(name)
            try:
                sections[name] = type(params).model_validate(
                    {**params.model_dump(), **overrides.params}
                )
            except ValueError as exc:
                raise ConfigError(str(exc), field=f"endpoints.{name}") from exc
    if sections:
        update["endpoints"] = profile.endpoints.model_copy(update=sections)
    return profile.model_copy(update=update) if update else profile


def build_endpoints(gateway: Gateway, options: LaunchOptions) -> None:
    """Every enabled kind's endpoints, in the registry's order, added to the gateway."""
    profile = gateway.profile
    grant = gateway.clock.grant if isinstance(gateway.clock, LockstepClock) else None
    services = GatewayServices(
        status_record=lambda: asdict(gateway.status()),
        health=gateway.health_snapshot,
        operators=gateway.operators,
        grant=grant,
        profile_json=profile.model_dump_json(),
    )
    factory_options = {
        name: overrides.options
        for name, overrides in _endpoint_overrides(options.endpoint_options).items()
    }
    for kind in endpoint_kinds():
        params = profile.endpoints.of(kind.name)
        if not params.enabled:
            continue
        context = EndpointContext(
            bench_id=profile.bench.id,
            bench_name=profile.bench.name,
            params=params,
            artifact=gateway.artifacts.views[kind.name],
            registry=gateway.artifacts.registry,
            image=gateway.acquisition.scp.image,
            acquisition=gateway.acquisition,
            cycle_s=profile.runtime.cycle_s,
            services=services,
            options=factory_options.get(kind.name, {}),
        )
        gateway.endpoints.extend(kind.build(context))


def launch(profile_name: str | None = None, options: LaunchOptions | None = None) -> Gateway:
    """A gateway with the endpoints the profile enables, ready to ``run``."""
    options = options or LaunchOptions()
    source = str(resolve(profile_name, "device_profiles", DEFAULT_PROFILE))
    profile = apply_overrides(load_profile(source), options)
    gateway = Gateway(profile, controller=options.controller, time_mode=options.time_mode)
    if options.ambient_c is not None:
        gateway.bench.set_ambient(Ambient(options.ambient_c, profile.ambient.pressure_kpa))
    if options.start_speed_rpm is not None or options.start_power_kw is not None:
        gateway.bench.set_steady(speed_rpm=options.start_speed_rpm, power_kw=options.start_power_kw)
    build_endpoints(gateway, options)
    if options.record_dir is not None:  # last: it sees what the others sent in the same cycle
        from hilgw.recording.endpoint import recorder_for
        from hilgw.recording.params import RecordParams

        params = RecordParams(
            Path(options.record_dir),
            rotate_s=options.record_rotate_s,
            rotate_mb=options.record_rotate_mb,
        )
        gateway.endpoints.append(recorder_for(gateway, params))
    # after the endpoints: a scenario's bus faults are checked against them
    if options.scenario is not None and options.start_speed_rpm is None:
        from hilgw.scenarios.driver import ScenarioDriver
        from hilgw.scenarios.loader import load_scenario

        parameters = dict(options.scenario_parameters or {})
        loaded = load_scenario(options.scenario, ambient_c=options.ambient_c, parameters=parameters)
        gateway.program = ScenarioDriver(gateway, loaded, max_rows=options.max_rows)
    return gateway


def build_gateway(
    profile_name: str | None = None,
    *,
    controller: ControllerKind = "internal",
    time_mode: str | None = None,
    **keywords: Any,
) -> Gateway:
    """:func:`launch` with the options as keywords: :class:`LaunchOptions`' fields, and
    the endpoint kinds' options by their command-line names (``can_interface="virtual"``,
    ``modbus_port=0``, ``zenoh_listen="off"``, ``opcua_port=-1``): the short form tests
    and scripts use."""
    names = {f for f in LaunchOptions.__dataclass_fields__ if f != "endpoint_options"}
    general = {k: v for k, v in keywords.items() if k in names}
    endpoint = {k: v for k, v in keywords.items() if k not in names and v is not None}
    options = LaunchOptions(
        controller=controller, time_mode=time_mode, endpoint_options=endpoint, **general
    )
    return launch(profile_name, options)
