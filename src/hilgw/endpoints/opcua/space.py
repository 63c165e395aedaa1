"""The OPC UA address space, generated from the channel registry (pure: no asyncua).

Layout under ``Objects`` (OPC UA Part 5 folders; string node ids in the bench's
namespace, index :data:`NAMESPACE_INDEX`, the first one a server registers)::

    <bench id>                 ns=2;s=bench
      SCP/        one Double variable per analog SCP channel   ns=2;s=scp.<name>
      Discrete/   one Boolean variable per discrete channel    ns=2;s=discrete.<name>
      RCP/        one Float array per RCP channel (the latest block)  ns=2;s=rcp.<name>
      Commands/   one writable variable per command            ns=2;s=command.<name>
                  TripReset()                                  ns=2;s=method.TripReset
      Status/     the gateway's status record                  ns=2;s=status.<field>

Every analog variable carries EngineeringUnits (an EUInformation made from the channel's
unit, UNECE code -1 when the unit is not one of the few mapped) and EURange (the
channel's low..high), as OPC UA Part 8's AnalogItemType does. The server process turns
this description into nodes; a description of its own means it can be checked (and
tested) without a server, as the Modbus register map is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from hilgw.channels.registry import ChannelRegistry, ChannelSpec
from hilgw.channels.schema import CommandParams
from hilgw.endpoints.opcua.params import OpcUaParams

#: the namespace index of the bench's nodes (0: OPC UA's, 1: the server's own URI)
NAMESPACE_INDEX = 2
DataType = Literal["Double", "Float", "Boolean", "Int32", "Int64", "String"]
Role = Literal["scp", "discrete", "rcp", "command", "status"]
TRIP_RESET = "TripReset"

#: UNECE Recommendation 20 common codes of the units the profiles use (OPC UA Part 8
#: §5.6.3: unitId = the code's characters packed into an Int32); others get -1
UNECE_CODES: dict[str, str] = {
    "rpm": "RPM",
    "1/min": "RPM",
    "kw": "KWT",
    "mw": "MAW",
    "w": "WTT",
    "c": "CEL",
    "degc": "CEL",
    "°c": "CEL",
    "k": "KEL",
    "kpa": "KPA",
    "mpa": "MPA",
    "pa": "PAL",
    "bar": "BAR",
    "%": "P1",
    "kg/s": "KGS",
    "m3/h": "MQH",
    "l/min": "L2",
    "knm": "B73",
    "nm": "NU",
    "kn": "B47",
    "n": "NEW",
    "deg": "DD",
    "mm": "MMT",
    "mm/s": "C16",
    "um": "4H",
    "g": "",  # acceleration in g has no UNECE code (GRM is the gram): -1
    "s": "SEC",
    "ms": "C26",
    "hz": "HTZ",
    "v": "VLT",
    "ma": "4K",
    "a": "AMP",
}


def unit_id(unit: str) -> int:
    """The EUInformation unitId of ``unit``: its UNECE code packed (Part 8 §5.6.3), or -1."""
    code = UNECE_CODES.get(unit.strip().lower(), "")
    if not code:
        return -1
    number = 0
    for char in code:
        number = (number << 8) | ord(char)
    return number


@dataclass(frozen=True, slots=True)
class Variable:
    """One variable node: where it sits, its type, units, range and what feeds it.

    ``index`` is the channel's position in its source: the process image (SCP and
    discrete), the acquisition's RCP block rows, the command list of the write records,
    or the status fields (:data:`STATUS_FIELDS`)."""

    identifier: str
    browse_name: str
    folder: str
    role: Role
    data_type: DataType
    index: int
    description: str = ""
    unit: str = ""
    low: float | None = None
    high: float | None = None
    writable: bool = False
    array_length: int = 0  # 0: a scalar
    rate_hz: float = 0.0  # the channel's sampling rate (0: not sampled)

    @property
    def node_id(self) -> str:
        return f"ns={NAMESPACE_INDEX};s={self.identifier}"

    @property
    def unit_id(self) -> int:
        return unit_id(self.unit)


@dataclass(frozen=True, slots=True)
class Folder:
    identifier: str
    browse_name: str
    description: str

    @property
    def node_id(self) -> str:
        return f"ns={NAMESPACE_INDEX};s={self.identifier}"


#: the status record's fields served under Status/ and their types (GatewayStatus)
STATUS_FIELDS: tuple[tuple[str, DataType, str], ...] = (
    ("cycle", "Int64", "runtime cycles since the start"),
    ("bench_time_s", "Double", "bench time, seconds"),
    ("time_mode", "String", "realtime, fast or lockstep"),
    ("controller", "String", "internal or external"),
    ("waiting_for_controller", "Boolean", "an external controller's heartbeat not yet seen"),
    ("overruns", "Int64", "cycles that missed their deadline"),
    ("rejected_commands", "Int64", "commands refused by every endpoint"),
    ("watchdog_fired", "Boolean", "the heartbeat watchdog tripped the bench"),
    ("protection_tripped", "Boolean", "the protection system tripped the bench"),
    ("trip_cause", "String", "why it tripped"),
    ("governor_mode", "String", "the governor's mode"),
    ("dyno_mode", "String", "the loading device's mode"),
    ("manual_operator", "String", "the operator holding manual control"),
    ("n_fr_rpm", "Double", "free-turbine speed (plant), rpm"),
    ("n_t_rpm", "Double", "gas-generator speed (plant), rpm"),
    ("torque_knm", "Double", "load torque (plant), kN m"),
    ("power_kw", "Double", "shaft power (plant), kW"),
    ("program", "String", "the running scenario or test program"),
    ("program_step", "Int64", "its step (1-based)"),
)
FOLDERS: tuple[Folder, ...] = (
    Folder("scp", "SCP", "slow channels: the newest reading of each"),
    Folder("discrete", "Discrete", "discrete inputs"),
    Folder("rcp", "RCP", "dynamic channels: the latest block of each, as a Float array"),
    Folder("command", "Commands", "command channels (writable by trusted clients)"),
    Folder("status", "Status", "the gateway's status record"),
)


@dataclass(slots=True)
class AddressSpace:
    """Every node of a bench's address space, and the problems found building it."""

    params: OpcUaParams
    namespace_uri: str
    bench_id: str
    variables: list[Variable]
    problems: list[tuple[str, str]]
    rcp_block_samples: int
    #: the command channels (the server checks writes against them)
    command_specs: tuple[ChannelSpec, ...] = ()

    def of(self, role: Role) -> list[Variable]:
        return [v for v in self.variables if v.role == role]

    @property
    def commands(self) -> tuple[str, ...]:
        """The command names, in the order of the write records' command numbers."""
        return tuple(v.browse_name for v in self.of("command"))

    @property
    def url(self) -> str:
        return self.params.url


def _command_type(spec: ChannelSpec) -> DataType:
    kind = spec.params.kind if isinstance(spec.params, CommandParams) else "analog"
    if kind == "discrete":
        return "Boolean"
    return "Double" if kind == "analog" else "Int32"


def build_address_space(
    registry: ChannelRegistry, params: OpcUaParams, bench_id: str, rcp_block_samples: int = 0
) -> AddressSpace:
    """The nodes of every SCP, discrete, RCP and command channel and the status record.

    ``rcp_block_samples`` (the acquisition's block length) sizes the RCP arrays; 0 leaves
    their length open (a profile check, before any acquisition exists)."""
    variables: list[Variable] = []
    problems: list[tuple[str, str]] = []
    for k, spec in enumerate(registry.group("scp", "discrete")):
        if spec.group == "discrete":
            variables.append(
                Variable(
                    f"discrete.{spec.name}",
                    spec.name,
                    "discrete",
                    "discrete",
                    "Boolean",
                    k,
                    spec.description,
                    rate_hz=spec.rate_hz,
                )
            )
        else:
            variables.append(
                Variable(
                    f"scp.{spec.name}",
                    spec.name,
                    "scp",
                    "scp",
                    "Double",
                    k,
                    spec.description,
                    spec.unit,
                    spec.low,
                    spec.high,
                    rate_hz=spec.rate_hz,
                )
            )
    for k, spec in enumerate(registry.group("rcp")):
        variables.append(
            Variable(
                f"rcp.{spec.name}",
                spec.name,
                "rcp",
                "rcp",
                "Float",
                k,
                spec.description,
                spec.unit,
                spec.low,
                spec.high,
                array_length=rcp_block_samples,
            )
        )
    for k, spec in enumerate(registry.group("command")):
        variables.append(
            Variable(
                f"command.{spec.name}",
                spec.name,
                "command",
                "command",
                _command_type(spec),
                k,
                spec.description,
                spec.unit,
                spec.low,
                spec.high,
                writable=True,
            )
        )
    for k, (name, data_type, description) in enumerate(STATUS_FIELDS):
        variables.append(
            Variable(f"status.{name}", name, "status", "status", data_type, k, description)
        )
    namespace_uri = params.namespace_for(bench_id)
    if ":" not in namespace_uri:
        problems.append(
            (
                "endpoints.opcua.namespace_uri",
                f"'{namespace_uri}' is not a URI (e.g. urn:hilgw:{bench_id})",
            )
        )
    security = params.security
    for field, path in (
        ("certificate", security.certificate),
        ("private_key", security.private_key),
    ):
        if path is not None and not path.is_file():
            problems.append((f"endpoints.opcua.security.{field}", f"no file {path}"))
    return AddressSpace(
        params,
        namespace_uri,
        bench_id,
        variables,
        problems,
        rcp_block_samples,
        tuple(registry.group("command")),
    )
