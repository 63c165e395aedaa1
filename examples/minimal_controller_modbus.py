"""A minimal external controller for a hilgw bench over Modbus TCP: pymodbus only.

minimal_controller.py over Modbus, every address and type from the exported register map:
it takes control, starts the engine (--start), holds Table 2's nominal mode for --hold-s,
stops, and exits 0 if the hold stayed in Table 2's band. Rules: `hilgw profile export-icd`.
"""

import argparse
import csv
import time

from pymodbus.client import ModbusTcpClient as Client

#: governor_mode 3: the governor holds the power; loading_mode 1: the brake holds n_FR
NOMINAL = {"governor_mode": 3, "power_setpoint_kw": 12000, "loading_mode": 1}
NOMINAL["speed_setpoint_rpm"] = 6500
BAND = {"n_fr_pickup_1_rpm": (6400, 6600), "torque_knm": (15.5, 22.5), "power_kw": (11760, 12240)}
TRIPS = ("gateway_watchdog_fired", "protection_tripped")


def datatype(row: dict) -> tuple[Client.DATATYPE, str]:
    """The row's pymodbus data type and word order (CDAB: the low word first)."""
    return Client.DATATYPE[row["type"].upper()], "little" if row["word_order"] == "CDAB" else "big"


def to_words(row: dict, value: float) -> list[int]:
    """A command as its registers: float32, or a uint16 (a mode, the heartbeat)."""
    return Client.convert_to_registers(value if row["words"] == "2" else int(value), *datatype(row))


def measured(row: dict, reply) -> float:
    """A measurement from its read's reply: a discrete input, float32 or a scaled code."""
    if row["type"] == "bool":
        return reply.bits[0]
    value = Client.convert_from_registers(reply.registers, *datatype(row))
    return value * float(row["scale"]) + float(row["offset"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--map", required=True, help="from hilgw profile export-modbus-map -o FILE")
    parser.add_argument("--start", action="store_true", help="start from standstill")
    for option, default in (("--host", "127.0.0.1"), ("--port", 5020), ("--device-id", 1)):
        parser.add_argument(option, type=type(default), default=default)
    for option, seconds in (("--reach-s", 300.0), ("--settle-s", 10.0), ("--hold-s", 60.0)):
        parser.add_argument(option, type=float, default=seconds)
    args = parser.parse_args()
    with open(args.map, newline="") as file:
        rows = {row["name"]: row for row in csv.DictReader(file)}
    holding = [row for row in rows.values() if row["table"] == "holding_register"]
    client, dev = Client(args.host, port=args.port), {"device_id": args.device_id}
    if not client.connect():
        raise SystemExit(f"no Modbus server on {args.host}:{args.port}")
    seen, beat, in_band, held = {}, 0, False, []
    phases = {"start": 1.0 * args.start, "reach": args.reach_s, "settle": args.settle_s}
    for phase, seconds in {**phases, "hold": args.hold_s, "stop": 5.0}.items():
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end and not (phase == "reach" and in_band):
            beat += 1  # the watchdog wants a heartbeat whose value changes
            values = {**NOMINAL, "heartbeat": beat % 256}
            # one write of all holding registers: the bench applies it whole, in one cycle
            words = [w for row in holding for w in to_words(row, values.get(row["name"], 0))]
            client.write_registers(int(holding[0]["address"]), words, **dev)  # contiguous
            for name in ("start", "stop"):  # coils, 1 in their phase: rising edges
                client.write_coil(int(rows[name]["address"]), name == phase, **dev)
            for name in (*BAND, *TRIPS):  # input registers, then discrete inputs
                at, count = int(rows[name]["address"]), int(rows[name]["words"])
                read = client.read_discrete_inputs if name in TRIPS else client.read_input_registers
                if not (got := read(at, count=count, **dev)).isError():
                    seen[name] = measured(rows[name], got)
            in_band = all(lo <= seen.get(name, -1) <= hi for name, (lo, hi) in BAND.items())
            if any(seen.get(flag) for flag in TRIPS):
                raise SystemExit(f"bench tripped: {[f for f in TRIPS if seen.get(f)]}")
            if phase == "hold":
                held.append((in_band, seen.get("n_fr_pickup_1_rpm", 0.0)))
            if beat % 20 == 0:  # once a second
                print(phase, *(f"{name}={seen.get(name, 0):.1f}" for name in BAND), flush=True)
            time.sleep(max(0.0, now + 0.05 - time.monotonic()))  # a period of 50 ms
    client.close()
    ok = bool(held) and all(good for good, _ in held)
    n_fr = [rpm for _, rpm in held] or [0.0]
    print(f"hold: n_FR mean {sum(n_fr) / len(n_fr):.1f} rpm, {min(n_fr):.1f}..{max(n_fr):.1f} rpm")
    print("nominal held in band" if ok else "FAILED: nominal not held in band")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
