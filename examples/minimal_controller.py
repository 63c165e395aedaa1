"""A minimal external controller for a hilgw bench over CAN: python-can + cantools only.

It takes control, starts the engine (--start), holds Table 2's nominal mode (n_FR 6,500 rpm,
12 MW) for --hold-s, stops, and exits 0 if the hold stayed in Table 2's band. The rules
it follows (heartbeat, E2E protection, modes, start/stop edges): `hilgw profile export-icd`.
"""

import argparse
import logging
import time

import can
import cantools

#: governor_mode 3: the governor holds the power; loading_mode 1: the brake holds n_FR
NOMINAL = {"governor_mode": 3, "power_setpoint_kw": 12000, "loading_mode": 1}
NOMINAL["speed_setpoint_rpm"] = 6500
BAND = {"n_fr_pickup_1_rpm": (6400, 6600), "torque_knm": (15.5, 22.5), "power_kw": (11760, 12240)}
TRIPS = ("gateway_watchdog_fired", "protection_tripped")


# CRC-8/SAE-J1850: poly 0x1D, init 0xFF, xor-out 0xFF
def crc8_sae_j1850(data: bytes) -> int:
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D if crc & 0x80 else crc << 1) & 0xFF
    return crc ^ 0xFF


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--dbc", required=True, help="from hilgw profile export-dbc -o FILE")
    parser.add_argument("--start", action="store_true", help="start from standstill")
    for option, default in (("--host", "127.0.0.1"), ("--port", 29536), ("--channel", "vcan0")):
        parser.add_argument(option, type=type(default), default=default)
    for option, seconds in (("--reach-s", 300.0), ("--settle-s", 10.0), ("--hold-s", 60.0)):
        parser.add_argument(option, type=float, default=seconds)
    args = parser.parse_args()
    logging.getLogger("can").setLevel(logging.ERROR)  # python-can warns on partial TCP reads
    db = cantools.database.load_file(args.dbc)
    commands = [m for m in db.messages if m.name.startswith("CMD_")]
    inputs = {m.frame_id: m for m in db.messages if {*BAND, *TRIPS} & set(m.signal_tree)}
    # tcp_tune: no Nagle delay on the small frames
    bus = can.Bus(args.channel, "socketcand", host=args.host, port=args.port, tcp_tune=True)
    seen, beat, in_band, held = {}, 0, False, []
    phases = {"start": 1.0 * args.start, "reach": args.reach_s, "settle": args.settle_s}
    for phase, seconds in {**phases, "hold": args.hold_s, "stop": 5.0}.items():
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end and not (phase == "reach" and in_band):
            beat += 1  # the watchdog wants a heartbeat whose value changes
            # `start` = 1 in the start phase, `stop` in the stop phase: rising edges
            values = {**NOMINAL, "heartbeat": beat % 256, phase: 1}
            for m in commands:
                signals = {s.name: values.get(s.name, 0) for s in m.signals}
                # E2E: +1 per frame per frame ID, mod 16 (every ID goes once a period here)
                signals[f"{m.name}_Counter"] = beat % 16
                data = bytearray(m.encode(signals))
                data[7] = crc8_sae_j1850(data[:7])  # over bytes 0-6, not the CAN ID
                bus.send(can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False))
            while (left := now + 0.01 - time.monotonic()) > 0:  # 10 ms: GenMsgCycleTime
                if (frame := bus.recv(left)) and (spec := inputs.get(frame.arbitration_id)):
                    # numbers: a cantools NamedSignalValue is always true, even for 0
                    seen.update(spec.decode(frame.data, decode_choices=False))
            in_band = all(lo <= seen.get(name, -1) <= hi for name, (lo, hi) in BAND.items())
            if any(seen.get(flag) for flag in TRIPS):
                raise SystemExit(f"bench tripped: {[f for f in TRIPS if seen.get(f)]}")
            if phase == "hold":
                held.append((in_band, seen.get("n_fr_pickup_1_rpm", 0.0)))
            if beat % 100 == 0:  # once a second
                print(phase, *(f"{name}={seen.get(name, 0):.1f}" for name in BAND), flush=True)
    ok = bool(held) and all(good for good, _ in held)
    n_fr = [rpm for _, rpm in held] or [0.0]
    print(f"hold: n_FR mean {sum(n_fr) / len(n_fr):.1f} rpm, {min(n_fr):.1f}..{max(n_fr):.1f} rpm")
    print("nominal held in band" if ok else "FAILED: nominal not held in band")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
