"""A minimal external controller for a hilgw bench over Modbus TCP: pymodbus only.

    hilgw profile export-modbus-map -o map.csv
    hilgw run --controller external --start-speed-rpm 6500 --start-power-kw 12000 &
    python examples/minimal_controller_modbus.py --map map.csv --hold-s 60
    # from standstill: `hilgw run --controller external &`, add --start --settle-s 60
    # (~4 min before the hold: ~130 s to Table 2's minimum mode, ~80 s up to nominal)

The same controller as minimal_controller.py (CAN), with every address from the map:
it takes control, optionally starts the engine, holds the nominal mode (Table 1/2: n_FR
6,500 rpm, 12 MW), stops, and exits 0 if the hold stayed in Table 2's nominal band.
What a controller author has to know (checked against the bench's code):
- The bench follows no command until it sees a heartbeat; the watchdog checks that the
  `heartbeat` register's VALUE changes (+1 per write here), timeout 0.5 s (the profile's
  heartbeat `timeout_s`). When it fires it reacts `trip` (runtime.watchdog_reaction's
  default): fuel off, brake to standstill, latched until `trip_reset` with the heartbeat
  back. Modbus needs no counter or CRC: TCP and the MBAP header carry the frame.
- One write-multiple-registers request is applied whole at one cycle boundary, so all
  holding registers go in one write per period (those between them are written 0).
- `start` (coil) is a rising edge: the start sequence cranks, purges (20 s), lights off,
  accelerates and hands the fuel to the governor, in the commanded governor_mode, at
  n_T ~5,700 rpm (~77 s after the start). `stop` (coil) is a rising edge too: fuel off,
  the brake brings n_FR to 0 while stop is held; the engine runs down.
- governor_mode 3 = power (the governor holds power_setpoint_kw), loading_mode 1 = speed
  (the brake holds speed_setpoint_rpm); the DBC's VAL_ tables or the profile list the rest.
"""

import argparse
import csv
import struct
import time

from pymodbus.client import ModbusTcpClient

#: Table 2's modes: the brake holds n_FR (loading_mode 1: speed), the governor the power
#: (governor_mode 3: power); the bands: n_FR ±100 rpm, Table 2's torque, Table 1's power
MINIMUM = {"speed_setpoint_rpm": 4500.0, "power_setpoint_kw": 3790.0}
MINIMUM_BAND = {"n_fr_pickup_1_rpm": (4400, 4600), "torque_knm": (6.0, 12.5)}
MINIMUM_BAND["power_kw"] = (3714, 3866)
NOMINAL = {"speed_setpoint_rpm": 6500.0, "power_setpoint_kw": 12000.0}
BAND = {"n_fr_pickup_1_rpm": (6400, 6600), "torque_knm": (15.5, 22.5)}
BAND["power_kw"] = (11760, 12240)
COMMANDS = ("heartbeat", "governor_mode", "loading_mode", *NOMINAL)
FLAGS = ("gateway_watchdog_fired", "protection_tripped")
PERIOD_S = 0.05  # well inside the heartbeat's 0.5 s


def encode(row: dict, value: float) -> list[int]:
    """A value as the row's register words (float32 or scaled 16-bit code)."""
    if row["type"] == "float32":
        high, low = struct.unpack(">HH", struct.pack(">f", value))
        return [low, high] if row["word_order"] == "CDAB" else [high, low]
    return [round((value - float(row["offset"])) / float(row["scale"])) & 0xFFFF]


def decode(row: dict, words: list[int]) -> float:
    if row["type"] == "float32":
        high, low = words[::-1] if row["word_order"] == "CDAB" else words
        return struct.unpack(">f", struct.pack(">HH", high, low))[0]
    code = words[0] - (0x10000 if row["type"] == "int16" and words[0] & 0x8000 else 0)
    return code * float(row["scale"]) + float(row["offset"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", required=True, help="hilgw profile export-modbus-map -o FILE")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=5020)
    parser.add_argument("--device-id", type=int, default=1)
    parser.add_argument("--start", action="store_true", help="start from standstill")
    parser.add_argument("--reach-s", type=float, default=300.0, help="time to reach the band")
    parser.add_argument("--settle-s", type=float, default=0.0, help="then settle this long")
    parser.add_argument("--hold-s", type=float, default=60.0)
    parser.add_argument("--stop-s", type=float, default=5.0, help="heartbeat after stop")
    args = parser.parse_args()

    with open(args.map, newline="") as file:
        rows = {row["name"]: row for row in csv.DictReader(file)}
    holding = [rows[n] for n in COMMANDS]
    first = min(int(r["address"]) for r in holding)
    count = max(int(r["address"]) + int(r["words"]) for r in holding) - first
    inputs = [rows[n] for n in BAND]
    in_first = min(int(r["address"]) for r in inputs)
    in_count = max(int(r["address"]) + int(r["words"]) for r in inputs) - in_first
    bits = [int(rows[n]["address"]) for n in FLAGS]
    client = ModbusTcpClient(args.host, port=args.port)
    if not client.connect():
        raise SystemExit(f"no Modbus server on {args.host}:{args.port}")
    dev = {"device_id": args.device_id}
    latest: dict[str, float] = {}
    beat = 0

    def one_period(values: dict[str, float]) -> None:
        """One write of the holding registers, the coils, then the measurements."""
        words = [0] * count
        for row in holding:
            at = int(row["address"]) - first
            words[at : at + int(row["words"])] = encode(row, values[row["name"]])
        client.write_registers(first, words, **dev)
        for name in ("start", "stop"):
            client.write_coil(int(rows[name]["address"]), bool(values[name]), **dev)
        got = client.read_input_registers(in_first, count=in_count, **dev)
        for row in inputs if not got.isError() else []:
            at = int(row["address"]) - in_first
            latest[row["name"]] = decode(row, got.registers[at : at + int(row["words"])])
        got = client.read_discrete_inputs(min(bits), count=max(bits) - min(bits) + 1, **dev)
        for name, address in zip(FLAGS, bits, strict=True) if not got.isError() else []:
            latest[name] = float(got.bits[address - min(bits)])

    def in_band(values: dict[str, float], band: dict = BAND) -> bool:
        return all(lo <= values.get(name, -1e9) <= hi for name, (lo, hi) in band.items())

    def phase(name: str, seconds: float, mode: dict, until: dict | None = None, **extra):
        """Command ``mode`` (+ ``extra``) for ``seconds`` or until in the band ``until``;
        the samples seen, None on a trip."""
        nonlocal beat
        t0, shown, samples = time.monotonic(), 0.0, []
        while (t := time.monotonic() - t0) < seconds and not (until and in_band(latest, until)):
            beat = (beat + 1) % 256  # the heartbeat: a value that changes
            modes = {"governor_mode": 3, "loading_mode": 1, "start": 0, "stop": 0}
            one_period({"heartbeat": beat, **modes, **mode, **extra})
            samples.append(dict(latest))
            if t >= shown:
                shown += 1.0
                shown_values = (f"{k}={latest.get(k, 0):.1f}" for k in BAND)
                print(f"{name} t={t:.1f} s", *shown_values, flush=True)
            if any(latest.get(flag) for flag in FLAGS):
                print("bench tripped:", [flag for flag in FLAGS if latest.get(flag)])
                return None
            time.sleep(max(0.0, t0 + t + PERIOD_S - time.monotonic()))
        return samples

    ok = True
    if args.start:  # like Table 2: start in the minimum mode (~130 s), then go to nominal
        ok = phase("start", 1.0, MINIMUM, start=1) is not None  # the rising edge
        ok = ok and phase("start", args.reach_s, MINIMUM, MINIMUM_BAND) is not None
        ok = ok and in_band(latest, MINIMUM_BAND)
    ok = ok and phase("reach", args.reach_s, NOMINAL, BAND) is not None
    ok = ok and in_band(latest) and phase("settle", args.settle_s, NOMINAL) is not None
    held = phase("hold", args.hold_s, NOMINAL) if ok else None
    ok = ok and bool(held) and all(in_band(sample) for sample in held)
    if held:
        n_fr = [sample["n_fr_pickup_1_rpm"] for sample in held]
        mean = sum(n_fr) / len(n_fr)
        print(f"hold: n_FR mean {mean:.1f} rpm, {min(n_fr):.1f}..{max(n_fr):.1f} rpm")
    phase("stop", args.stop_s, NOMINAL, stop=1)  # rising edge; the heartbeat goes on meanwhile
    client.close()
    print("nominal held in band" if ok else "FAILED: nominal not held in band")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
