"""A minimal external controller for a hilgw bench over CAN: python-can + cantools only.

    hilgw profile export-dbc -o bench.dbc
    hilgw run --controller external --start-speed-rpm 6500 --start-power-kw 12000 &
    python examples/minimal_controller.py --dbc bench.dbc --hold-s 60
    # from standstill: `hilgw run --controller external &`, add --start --settle-s 60
    # (~4 min before the hold: ~130 s to Table 2's minimum mode, ~80 s up to nominal)

It takes control, optionally starts the engine, holds the nominal mode (paper's Table 1/2:
n_FR 6,500 rpm, 12 MW), stops, and exits 0 if the hold stayed in Table 2's nominal band.
What a controller author has to know (checked against the bench's code):
- The bench follows no command until it sees a heartbeat; the watchdog checks that the
  heartbeat's VALUE changes (+1 per frame here), timeout 0.5 s (the profile's heartbeat
  `timeout_s`). When it fires it reacts `trip` (runtime.watchdog_reaction's default):
  fuel off, brake to standstill, latched until `trip_reset` with the heartbeat back.
- Every CMD_* frame is E2E-protected: <FRAME>_Counter (bits 48-51) counts +1 per frame
  per frame ID, mod 16; a repeat is refused (counter_repeat), as is a step back or more
  than 7 ahead (counter_jump). <FRAME>_CRC (byte 7) is CRC-8/SAE-J1850 (poly 0x1D, init
  0xFF, xorout 0xFF) over bytes 0-6; the CAN ID is not included. Refused frames are
  counted in `gateway_rejected_commands` and nothing in them is applied.
- `start` is a rising edge: the start sequence cranks, purges (20 s), lights off,
  accelerates and hands the fuel to the governor, in the commanded governor_mode, at
  n_T ~5,700 rpm (~77 s after the start). `stop` is a rising edge too: fuel off, the
  brake brings n_FR to 0 while stop is held; the engine runs down.
- governor_mode 3 = power (the bench's governor holds power_setpoint_kw), loading_mode
  1 = speed (the brake holds speed_setpoint_rpm): the DBC's VAL_ tables list the rest.
"""

import argparse
import logging
import time

import can
import cantools

#: Table 2's modes: the brake holds n_FR (loading_mode 1: speed), the governor the power
#: (governor_mode 3: power); the bands: n_FR ±100 rpm, Table 2's torque, Table 1's power
MINIMUM = {"speed_setpoint_rpm": 4500.0, "power_setpoint_kw": 3790.0}
MINIMUM_BAND = {"n_fr_pickup_1_rpm": (4400, 4600), "torque_knm": (6.0, 12.5)}
MINIMUM_BAND["power_kw"] = (3714, 3866)
NOMINAL = {"speed_setpoint_rpm": 6500.0, "power_setpoint_kw": 12000.0}
BAND = {"n_fr_pickup_1_rpm": (6400, 6600), "torque_knm": (15.5, 22.5)}
BAND["power_kw"] = (11760, 12240)
FLAGS = ("gateway_watchdog_fired", "protection_tripped")


def crc8_sae_j1850(data: bytes) -> int:
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dbc", required=True, help="hilgw profile export-dbc -o FILE")
    parser.add_argument("--host", default="127.0.0.1", help="socketcand server")
    parser.add_argument("--port", type=int, default=29536)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--start", action="store_true", help="start from standstill")
    parser.add_argument("--reach-s", type=float, default=300.0, help="time to reach the band")
    parser.add_argument("--settle-s", type=float, default=0.0, help="then settle this long")
    parser.add_argument("--hold-s", type=float, default=60.0)
    parser.add_argument("--stop-s", type=float, default=5.0, help="heartbeat after stop")
    args = parser.parse_args()

    logging.getLogger("can").setLevel(logging.ERROR)  # python-can warns on partial TCP reads
    db = cantools.database.load_file(args.dbc)
    commands = [m for m in db.messages if m.senders == ["CONTROLLER"] and m.name != "SYNC"]
    period_s = commands[0].cycle_time / 1000.0  # GenMsgCycleTime: 10 ms
    wanted = set(BAND) | set(FLAGS)
    inputs = {m.frame_id: m for m in db.messages if wanted & {s.name for s in m.signals}}
    bus = can.Bus(
        args.channel, interface="socketcand", host=args.host, port=args.port, tcp_tune=True
    )  # tcp_tune: no Nagle delay on the small frames
    counters = {m.frame_id: 0 for m in commands}
    latest: dict[str, float] = {}
    beat = 0

    def one_period(values: dict[str, float]) -> None:
        """Send every command frame carrying one of ``values``, then read until the next."""
        for m in commands:
            if not any(s.name in values for s in m.signals):
                continue
            signals = {s.name: values.get(s.name, 0) for s in m.signals}
            signals[f"{m.name}_Counter"] = counters[m.frame_id]  # <FRAME>_CRC: 0 for now
            data = bytearray(m.encode(signals))
            data[7] = crc8_sae_j1850(data[:7])
            counters[m.frame_id] = (counters[m.frame_id] + 1) % 16
            bus.send(
                can.Message(
                    arbitration_id=m.frame_id, data=data, is_extended_id=m.is_extended_frame
                )
            )
        deadline = time.monotonic() + period_s
        while (left := deadline - time.monotonic()) > 0:
            frame = bus.recv(timeout=left)
            if frame is not None and frame.arbitration_id in inputs:
                spec = inputs[frame.arbitration_id]  # numbers, not the VAL_ names:
                latest.update(spec.decode(frame.data, decode_choices=False))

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
    bus.shutdown()
    print("nominal held in band" if ok else "FAILED: nominal not held in band")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
