"""What a scenario file says about a fault: its kind, what it acts on, when it starts and
how long it lasts, validated on load, and how it starts on its layer.

Every fault kind is one class here, a member of one pydantic discriminated union on
``kind``: the class carries the kind's own parameters (required ones required, with
their ranges) and knows how the kind acts, so the injector calls the spec's methods and
keeps no lists of kind names, and the README's fault table is checked against the union
(``tests/test_fault_kinds.py``). Validating :class:`FaultSpec` (as a field type or with
``FaultSpec.model_validate``) picks the class by ``kind``.

Faults come in three layers, each a base class that says what the layer's faults act on
and how one is started, followed and stopped there:

* sensor/channel (:class:`ChannelFaultSpec`; ``channels``: names or shell patterns of
  SCP or RCP channels): the kind builds the channel-layer object
  (:mod:`hilgw.channels.faults`) that the channels apply;
* bus (:class:`BusFaultSpec`; ``endpoint``: an endpoint kind, can, modbus, zenoh ...;
  ``targets``: message or channel names, all when empty; ``direction``; ``probability``
  applies it to a share of the messages): the kind builds the endpoint-layer
  :class:`~hilgw.endpoints.faults.BusFault`;
* plant (:class:`PlantFaultSpec`): the kind names the fault switch it sets
  (:mod:`hilgw.plant.faults`), on the gas turbine or on the loading device, which
  declares its own switches (a brake's water supply), and what value it sets.

Every fault starts when its trigger fires (``start``: ``after_s`` from when it is armed,
then optionally once a condition holds, then optionally at a random moment with
``probability_per_s``) and lasts ``duration_s``, or until a step clears it.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol, get_args

from pydantic import (
    Field,
    GetCoreSchemaHandler,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import CoreSchema, InitErrorDetails, PydanticCustomError, core_schema

from hilgw.channels import faults as channel_faults
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.endpoints.registry import endpoint_kinds
from hilgw.errors import ConfigError, ScenarioError
from hilgw.scenarios.conditions import Condition
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

if TYPE_CHECKING:
    from hilgw.channels.rcp import RcpSystem
    from hilgw.channels.scp import ScpSystem
    from hilgw.endpoints.base import Endpoint
    from hilgw.scenarios.plant_switch import PlantFaultSwitch

Layer = Literal["sensor", "bus", "plant"]
#: the fields every fault has, whatever its kind
COMMON_FIELDS = ("id", "kind", "start", "duration_s", "seed")


class Trigger(StrictModel):
    """When an armed fault starts: after a time, then on a condition, then by chance."""

    after_s: NonNegativeFloat = 0.0
    when: Condition | None = None
    probability_per_s: float | None = Field(None, gt=0.0, le=1000.0)


class FaultSites(Protocol):
    """What a fault acts on in one run (the injector's view of its gateway)."""

    @property
    def plant(self) -> PlantFaultSwitch:
        """The bench's plant fault switches."""

    def channels_of(self, spec: ChannelFaultSpec, field: str = "") -> list[str]:
        """The SCP and RCP channels a sensor fault's names and patterns select."""

    def channel_system(self, name: str) -> ScpSystem | RcpSystem:
        """The channel system (SCP or RCP) channel ``name`` belongs to."""

    def clear_channels(self, fault_id: str) -> None:
        """End fault ``fault_id`` on every channel."""

    def endpoint(self, kind: str) -> Endpoint | None:
        """The run's endpoint of ``kind`` (None: the run has none)."""

    def endpoint_kinds(self) -> list[str]:
        """The kinds of the run's endpoints."""


class FaultSpec(StrictModel):
    """One fault of a scenario: the fields every kind has, and the union of the kinds.

    As a field type (or through ``FaultSpec.model_validate``) it validates as the
    discriminated union of every kind class (:data:`FAULT_SPECS`), so a scenario's fault
    is an instance of its kind's class.
    """

    #: the layer the kind acts in
    layer: ClassVar[Layer]
    #: the fields the layer adds (what its faults act on), beyond :data:`COMMON_FIELDS`
    layer_fields: ClassVar[tuple[str, ...]] = ()

    id: str = Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    kind: str
    start: Trigger = Trigger()
    duration_s: PositiveFloat | None = None
    seed: int = 0

    @classmethod
    def __get_pydantic_core_schema__(
        cls, source: type[Any], handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        """The root validates as the union of the kinds; each kind as itself."""
        kinds = globals().get("FAULT_SPECS")  # None while this module is being defined
        if cls.__qualname__ != "FaultSpec" or cls.__module__ != __name__ or kinds is None:
            return handler(source)
        tagged = core_schema.tagged_union_schema(
            {kind_of(spec): handler.generate_schema(spec) for spec in kinds},
            discriminator="kind",
        )
        return core_schema.no_info_wrap_validator_function(_kind_first, tagged)

    @classmethod
    def parameters(cls) -> tuple[str, ...]:
        """The kind's own parameters: its fields beyond the common and the layer's."""
        skip = set(COMMON_FIELDS) | set(cls.layer_fields)
        return tuple(name for name in cls.model_fields if name not in skip)

    @classmethod
    def required_parameters(cls) -> tuple[str, ...]:
        """The kind's parameters a scenario must give."""
        return tuple(name for name in cls.parameters() if cls.model_fields[name].is_required())

    @model_validator(mode="before")
    @classmethod
    def _check_shape(cls, data: Any) -> Any:
        """A fault's missing or misplaced fields in the words a scenario author needs
        ("needs delta", "takes no channels") instead of pydantic's generic ones."""
        if not isinstance(data, dict) or "kind" not in cls.model_fields:
            return data
        kind = data.get("kind", "")
        data = {k: v for k, v in data.items() if not (k in ("channels", "targets") and v == [])}
        fields = cls.model_fields
        if "channels" in data and "channels" not in fields:
            raise ValueError(f"a '{kind}' fault takes no channels")
        if ("endpoint" in data or "targets" in data) and "endpoint" not in fields:
            raise ValueError(f"a '{kind}' fault takes no endpoint or targets")
        if "channels" in fields and not data.get("channels"):
            raise ValueError(f"a '{kind}' fault needs channels (names or patterns)")
        if "endpoint" in fields and data.get("endpoint") is None:
            known = ", ".join(k.name for k in endpoint_kinds())
            raise ValueError(f"a '{kind}' fault needs endpoint: one of {known}")
        missing = [name for name in cls.required_parameters() if data.get(name) is None]
        if missing:
            raise ValueError(f"a '{kind}' fault needs {', '.join(missing)}")
        known = globals().get("PARAMETERS", ())
        extra = sorted(name for name in data if name in known and name not in fields)
        if extra:
            raise ValueError(f"a '{kind}' fault takes no {', '.join(extra)}")
        return data

    # -- how the fault acts, on its layer --

    @abstractmethod
    def check(self, sites: FaultSites, field: str) -> None:
        """Raise a ScenarioError naming ``field`` when the fault cannot act in this run."""

    @abstractmethod
    def apply(self, sites: FaultSites, t_s: float) -> str:
        """Start the fault on its layer; returns what it acts on (events, reports)."""

    def follow(self, sites: FaultSites, t_s: float) -> None:
        """Advance a fault that changes while active (called every cycle it is)."""

    @abstractmethod
    def stop(self, sites: FaultSites) -> None:
        """End the fault: what it acted on back to healthy."""


def kind_of(spec: type[FaultSpec]) -> str:
    """The ``kind`` a fault class validates (its one Literal value)."""
    (kind,) = get_args(spec.model_fields["kind"].annotation)
    return str(kind)


def _one_of(kinds: list[str]) -> str:
    """'a', 'b' or 'c' (as pydantic lists a Literal's values)."""
    quoted = [repr(kind) for kind in kinds]
    return f"{', '.join(quoted[:-1])} or {quoted[-1]}" if len(quoted) > 1 else "".join(quoted)


def _kind_first(data: Any, handler: Callable[[Any], Any]) -> Any:
    """Validate the union with errors located as in a scenario file: an unknown kind at
    ``kind`` (listing the known ones), a kind's own errors at their field, without the
    union's tag in the path (so the file's line is found)."""
    if isinstance(data, dict):
        kind = data.get("kind")
        if kind is None or kind not in FAULT_KINDS:
            detail: InitErrorDetails = (
                {"type": "missing", "loc": ("kind",), "input": data}
                if kind is None
                else {
                    "type": "literal_error",
                    "loc": ("kind",),
                    "input": kind,
                    "ctx": {"expected": _one_of(list(FAULT_KINDS))},
                }
            )
            raise ValidationError.from_exception_data("FaultSpec", [detail])
    try:
        return handler(data)
    except ValidationError as exc:
        details: list[InitErrorDetails] = []
        for err in exc.errors(include_url=False):
            loc = tuple(err["loc"])
            if loc and loc[0] in FAULT_KINDS:
                loc = loc[1:]
            error = PydanticCustomError(err["type"], err["msg"])
            details.append({"type": error, "loc": loc, "input": err["input"]})
        raise ValidationError.from_exception_data("FaultSpec", details) from None


# -- sensor and channel faults --


class ChannelFaultSpec(FaultSpec):
    """A fault of measuring channels: the kind builds the channel-layer object."""

    layer: ClassVar[Layer] = "sensor"
    layer_fields: ClassVar[tuple[str, ...]] = ("channels",)

    channels: list[str] = Field(min_length=1, description="channel names or shell patterns")

    @abstractmethod
    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        """The channel-layer fault, started at bench time ``t_s`` (``seed``: per channel)."""

    def check(self, sites: FaultSites, field: str) -> None:
        for name in sites.channels_of(self, field):
            system = sites.channel_system(name)
            try:  # a dry run: the channel layer says whether the fault fits the sensor
                system.inject(name, self.id, self.channel_fault(0.0, seed=self.seed))
            except ConfigError as exc:
                raise ScenarioError(exc.reason, field=field) from exc
            finally:
                system.clear(self.id)

    def apply(self, sites: FaultSites, t_s: float) -> str:
        names = sites.channels_of(self)
        for k, name in enumerate(names):
            fault = self.channel_fault(t_s, seed=self.seed + k)
            sites.channel_system(name).inject(name, self.id, fault)
        return ", ".join(names)

    def stop(self, sites: FaultSites) -> None:
        sites.clear_channels(self.id)


class StuckAtFault(ChannelFaultSpec):
    """The reading freezes at ``value``, or at the reading when the fault starts."""

    kind: Literal["stuck_at"]
    value: float | None = Field(None, description="engineering units; none: the onset reading")

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.StuckAt(self.value)


class OffsetFault(ChannelFaultSpec):
    """A constant error (a zero shift, a mis-calibration)."""

    kind: Literal["offset"]
    delta: float = Field(description="engineering units")

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Offset(self.delta)


class DisagreementFault(ChannelFaultSpec):
    """One pickup of a redundant set reads ``delta`` off the others: an offset on the one
    channel named."""

    kind: Literal["disagreement"]
    delta: float = Field(description="engineering units")

    @model_validator(mode="after")
    def _one_channel(self) -> DisagreementFault:
        if len(self.channels) != 1:
            raise ValueError("a 'disagreement' fault names the one pickup that disagrees")
        return self

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Offset(self.delta)


class DriftFault(ChannelFaultSpec):
    """An offset growing from the fault's start."""

    kind: Literal["drift"]
    rate_per_s: float = Field(description="engineering units per second")

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Drift(self.rate_per_s, start_s=t_s)


class NoiseFault(ChannelFaultSpec):
    """Extra Gaussian noise, seeded per channel."""

    kind: Literal["noise"]
    sigma: PositiveFloat = Field(description="standard deviation, engineering units")

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Noise(self.sigma, seed=seed)


class SpikesFault(ChannelFaultSpec):
    """Samples hit at random by spikes of +-``amplitude`` (EMI, a loose contact)."""

    kind: Literal["spikes"]
    amplitude: float = Field(description="engineering units")
    probability: float = Field(0.01, gt=0.0, le=1.0, description="per sample")

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Spikes(self.amplitude, self.probability, seed=seed)


class DropoutFault(ChannelFaultSpec):
    """No new samples: NaN and stale, or the last reading held."""

    kind: Literal["dropout"]
    hold_last: bool = False

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Dropout(hold_last=self.hold_last)


class OpenCircuitFault(ChannelFaultSpec):
    """A broken wire: NE43 fault current on a 4-20 mA loop, burnout on a thermocouple."""

    kind: Literal["open_circuit"]

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.OpenCircuit()


class SaturationFault(ChannelFaultSpec):
    """The ADC pinned at its top code (``high``) or its bottom code."""

    kind: Literal["saturation"]
    high: bool = True

    def channel_fault(self, t_s: float, seed: int) -> channel_faults.ChannelFault:
        return channel_faults.Saturation(high=self.high)


# -- bus faults --


class BusFaultSpec(FaultSpec):
    """A fault of one endpoint's traffic: the kind builds the endpoint-layer BusFault
    (which kinds an endpoint applies is the endpoint's to say, checked before the run)."""

    layer: ClassVar[Layer] = "bus"
    layer_fields: ClassVar[tuple[str, ...]] = ("endpoint", "targets", "direction", "probability")

    kind: BusFaultKind
    endpoint: str = Field(description="an endpoint kind of the registry: can, modbus, zenoh, ...")
    targets: list[str] = Field(default_factory=list, description="all traffic when empty")
    direction: Literal["tx", "rx"] = "tx"
    probability: float = Field(1.0, gt=0.0, le=1.0, description="share of the messages hit")

    @field_validator("endpoint")
    @classmethod
    def _known_endpoint(cls, name: str) -> str:
        known = [kind.name for kind in endpoint_kinds()]
        if name not in known:
            raise ValueError(f"no endpoint kind '{name}' (known: {', '.join(known)})")
        return name

    def bus_fault(self) -> BusFault:
        """The endpoint-layer object of this fault."""
        return BusFault(
            self.kind,
            targets=frozenset(self.targets),
            direction=self.direction,
            probability=self.probability,
            seed=self.seed,
        )

    def check(self, sites: FaultSites, field: str) -> None:
        endpoint = sites.endpoint(self.endpoint)
        if endpoint is None:
            have = ", ".join(sites.endpoint_kinds()) or "none (offline run)"
            raise ScenarioError(
                f"a '{self.kind}' fault needs the {self.endpoint} endpoint; this run has {have}",
                field=field,
            )
        try:
            endpoint.check_fault(self.bus_fault())
        except ConfigError as exc:
            raise ScenarioError(exc.reason, field=field) from exc

    def apply(self, sites: FaultSites, t_s: float) -> str:
        endpoint = sites.endpoint(self.endpoint)
        if endpoint is None:  # checked before the run; an endpoint cannot vanish
            raise ScenarioError(f"no {self.endpoint} endpoint", field=self.id)
        endpoint.inject_fault(self.id, self.bus_fault())
        return f"{self.endpoint} {', '.join(self.targets) or 'all traffic'}"

    def stop(self, sites: FaultSites) -> None:
        endpoint = sites.endpoint(self.endpoint)
        if endpoint is not None:
            endpoint.clear_fault(self.id)


class DropFault(BusFaultSpec):
    """Messages are not sent (``direction: rx``: received commands are lost)."""

    kind: Literal["drop"]


class DelayFault(BusFaultSpec):
    """Messages leave late (Modbus: the answer is delayed)."""

    kind: Literal["delay"]
    delay_s: PositiveFloat

    def bus_fault(self) -> BusFault:
        fault = super().bus_fault()
        fault.delay_s = self.delay_s
        return fault


class DuplicateFault(BusFaultSpec):
    """Every affected message goes out twice."""

    kind: Literal["duplicate"]


class CorruptFault(BusFaultSpec):
    """A payload bit is flipped after encoding."""

    kind: Literal["corrupt"]


class StopFault(BusFaultSpec):
    """Transmission of the affected messages stops."""

    kind: Literal["stop"]


class ErrorFramesFault(BusFaultSpec):
    """The CAN node puts error frames on the bus."""

    kind: Literal["error_frames"]


class BusOffFault(BusFaultSpec):
    """The CAN node goes bus-off: error frames, then silence both ways."""

    kind: Literal["bus_off"]


class ExceptionFault(BusFaultSpec):
    """Modbus requests on the affected registers get an exception response."""

    kind: Literal["exception"]
    exception_code: int = Field(4, description="the Modbus exception code (4: device failure)")

    def bus_fault(self) -> BusFault:
        fault = super().bus_fault()
        fault.exception_code = self.exception_code
        return fault


class NoResponseFault(BusFaultSpec):
    """Modbus requests get no answer (the client times out)."""

    kind: Literal["no_response"]


class StaleFault(BusFaultSpec):
    """Modbus registers stop being refreshed."""

    kind: Literal["stale"]


# -- plant faults --


class PlantFaultSpec(FaultSpec):
    """A fault of the plant: it sets one fault switch (:mod:`hilgw.plant.faults`), found by
    name on the gas turbine or on the loading device, which declares its own; a bench
    whose device lacks the switch refuses the fault before the run."""

    layer: ClassVar[Layer] = "plant"
    #: the fault switch the kind sets
    switch: ClassVar[str]
    #: what the fault acts on, for events and reports
    acts_on: ClassVar[str]

    def switch_name(self) -> str:
        """The fault switch this fault sets (a kind's own, or one a scenario names)."""
        return self.switch

    def level(self, plant: PlantFaultSwitch) -> bool | float:
        """The value the switch takes while the fault is active."""
        return True

    def target(self) -> str:
        """What the fault acts on, with its severity where it has one."""
        return self.acts_on

    def check(self, sites: FaultSites, field: str) -> None:
        problem = sites.plant.problem(self)
        if problem:
            raise ScenarioError(problem, field=field)

    def apply(self, sites: FaultSites, t_s: float) -> str:
        sites.plant.turn_on(self, t_s)
        return self.target()

    def stop(self, sites: FaultSites) -> None:
        sites.plant.turn_off(self)


class SeverityFault(PlantFaultSpec):
    """A plant fault of graded severity: the switch takes the device's value for it (the
    severity itself unless the device maps it to a physical unit)."""

    severity: float

    def level(self, plant: PlantFaultSwitch) -> bool | float:
        return plant.level(self.switch_name(), self.severity)


class WaterSupplyLossFault(PlantFaultSpec):
    """The brake's make-up water supply fails (the accumulator drains)."""

    kind: Literal["water_supply_loss"]
    switch: ClassVar[str] = "water_supply_lost"
    acts_on: ClassVar[str] = "brake water supply"


class InletValveStuckFault(PlantFaultSpec):
    """The brake's inlet valve freezes where it is."""

    kind: Literal["inlet_valve_stuck"]
    switch: ClassVar[str] = "inlet_valve_stuck"
    acts_on: ClassVar[str] = "brake inlet valve"


class OutletValveStuckFault(PlantFaultSpec):
    """The brake's outlet valve freezes where it is."""

    kind: Literal["outlet_valve_stuck"]
    switch: ClassVar[str] = "outlet_valve_stuck"
    acts_on: ClassVar[str] = "brake outlet valve"


class CavitationFault(SeverityFault):
    """Air ingress at the brake's inlet: ``severity`` is the share of complete cavitation
    at the accumulator's regulated pressure."""

    kind: Literal["cavitation"]
    switch: ClassVar[str] = "cavitation_kpa"
    acts_on: ClassVar[str] = "brake inlet"
    severity: float = Field(gt=0.0, le=1.0, description="share of complete cavitation")

    def target(self) -> str:
        return f"brake inlet (cavitation {self.severity:g})"


class FuelValveStuckFault(PlantFaultSpec):
    """The gas regulator sticks where it is."""

    kind: Literal["fuel_valve_stuck"]
    switch: ClassVar[str] = "fuel_valve_stuck"
    acts_on: ClassVar[str] = "gas regulator"


class CompressorFoulingFault(SeverityFault):
    """A fouled compressor: ``severity`` is the fraction of available power lost."""

    kind: Literal["compressor_fouling"]
    switch: ClassVar[str] = "fouling_power_loss"
    acts_on: ClassVar[str] = "compressor"
    severity: float = Field(gt=0.0, lt=1.0, description="fraction of power lost")

    def target(self) -> str:
        return f"compressor ({100 * self.severity:g} % power lost)"


class FlameOutFault(PlantFaultSpec):
    """Combustion is lost; clearing it relights nothing (a new start does)."""

    kind: Literal["flame_out"]
    switch: ClassVar[str] = "flame_out"
    acts_on: ClassVar[str] = "combustor"


class LoadCellDriftFault(PlantFaultSpec):
    """The torque-arm load cell's reading drifts at ``rate_per_s`` from the fault's start
    (the plant has no clock: the offset is advanced every cycle)."""

    kind: Literal["load_cell_drift"]
    switch: ClassVar[str] = "load_cell_offset_kn"
    acts_on: ClassVar[str] = "torque-arm load cell"
    rate_per_s: float = Field(description="kN/s")

    def apply(self, sites: FaultSites, t_s: float) -> str:
        sites.plant.note_start(self, t_s)  # the offset grows from the next cycle
        return f"torque-arm load cell ({self.rate_per_s:g} kN/s)"

    def follow(self, sites: FaultSites, t_s: float) -> None:
        plant = sites.plant
        plant.hold(self.switch_name(), self.rate_per_s * (t_s - plant.started_s(self, t_s)))


class NoLightOffFault(PlantFaultSpec):
    """The igniter sparks in vain: the light-off timeout trips."""

    kind: Literal["no_light_off"]
    switch: ClassVar[str] = "no_light_off"
    acts_on: ClassVar[str] = "ignition system (no light-off)"


class HungStartFault(SeverityFault):
    """A weak starter: ``severity`` is the fraction of its torque lost."""

    kind: Literal["hung_start"]
    switch: ClassVar[str] = "starter_torque_loss"
    acts_on: ClassVar[str] = "starter"
    severity: float = Field(gt=0.0, le=1.0, description="fraction of starter torque lost")

    def target(self) -> str:
        return f"starter ({100 * self.severity:g} % torque lost)"


class HotStartFault(SeverityFault):
    """The fuel metering valve over-delivers: G_FS = (1 + severity)*f1(A_DI)."""

    kind: Literal["hot_start"]
    switch: ClassVar[str] = "fuel_metering_excess"
    acts_on: ClassVar[str] = "fuel metering valve"
    severity: float = Field(gt=0.0, description="fraction of extra fuel")

    def target(self) -> str:
        return f"fuel metering valve ({100 * self.severity:g} % over-delivery)"


class DeviceFault(PlantFaultSpec):
    """Any fault switch the bench's loading device declares, by its name: a device brings
    its own faults (a pump basin's level, a cooling tower, a converter), and a scenario
    injects them without a fault kind of their own. ``severity`` is given for a graded
    switch (the device maps it to its unit, as for :class:`SeverityFault`) and left out
    for an on/off one."""

    kind: Literal["device_fault"]
    #: the device's fault switch (``hilgw profile check`` lists none; the run refuses an
    #: unknown one before it starts, naming the device's switches)
    fault: str = Field(min_length=1, max_length=64, pattern=r"^[a-z][a-z0-9_]*$")
    severity: float | None = Field(None, ge=0.0, description="for a graded switch")

    def switch_name(self) -> str:
        return self.fault

    def level(self, plant: PlantFaultSwitch) -> bool | float:
        if self.severity is None:
            return True
        return plant.level(self.fault, self.severity)

    def target(self) -> str:
        graded = "" if self.severity is None else f" (severity {self.severity:g})"
        return f"loading device: {self.fault}{graded}"

    def check(self, sites: FaultSites, field: str) -> None:
        problem = sites.plant.device_problem(self.fault, self.severity is not None)
        if problem:
            raise ScenarioError(f"a 'device_fault' fault: {problem}", field=field)


# -- the union --

SENSOR_FAULTS: tuple[type[ChannelFaultSpec], ...] = (
    StuckAtFault,
    OffsetFault,
    DriftFault,
    NoiseFault,
    SpikesFault,
    DropoutFault,
    OpenCircuitFault,
    SaturationFault,
    DisagreementFault,
)
BUS_FAULTS: tuple[type[BusFaultSpec], ...] = (
    DropFault,
    DelayFault,
    DuplicateFault,
    CorruptFault,
    StopFault,
    ErrorFramesFault,
    BusOffFault,
    ExceptionFault,
    NoResponseFault,
    StaleFault,
)
PLANT_FAULTS: tuple[type[PlantFaultSpec], ...] = (
    WaterSupplyLossFault,
    InletValveStuckFault,
    OutletValveStuckFault,
    CavitationFault,
    FuelValveStuckFault,
    CompressorFoulingFault,
    FlameOutFault,
    LoadCellDriftFault,
    NoLightOffFault,
    HungStartFault,
    HotStartFault,
    DeviceFault,
)
FAULT_SPECS: tuple[type[FaultSpec], ...] = (*SENSOR_FAULTS, *BUS_FAULTS, *PLANT_FAULTS)
#: kind -> its class
FAULT_KINDS: Mapping[str, type[FaultSpec]] = MappingProxyType(
    {kind_of(spec): spec for spec in FAULT_SPECS}
)
SENSOR_KINDS: tuple[str, ...] = tuple(kind_of(spec) for spec in SENSOR_FAULTS)
BUS_KINDS: tuple[str, ...] = tuple(kind_of(spec) for spec in BUS_FAULTS)
PLANT_KINDS: tuple[str, ...] = tuple(kind_of(spec) for spec in PLANT_FAULTS)
#: every field some kind has beyond the common ones (a fault given one its kind lacks is
#: told "takes no ...", any other unknown key is pydantic's "extra inputs")
PARAMETERS: frozenset[str] = frozenset(
    name for spec in FAULT_SPECS for name in spec.model_fields if name not in COMMON_FIELDS
)

FaultSpec.model_rebuild(force=True)
