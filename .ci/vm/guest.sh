#!/usr/bin/env bash
# Guest side (inside the VM): vcan0, candump, the gateway, the reference controller,
# cansend's bad frames, then the controller's silence until the watchdog reacts.
# Python is 30-50x slower here, so the run is lockstep: bench time only moves on SYNC.
set -u
work=$1
python=$2
hilgw() { "$python" -m hilgw.cli "$@"; }
cd "$work"
export HOME="$work" PYTHONDONTWRITEBYTECODE=1 MPLBACKEND=Agg
modprobe vcan && modprobe can-raw && modprobe can-bcm
ip link add dev vcan0 type vcan && ip link set vcan0 up
ip -details link show vcan0 > vcan0.txt
source ./inject.env
candump -L vcan0 > candump.log &
dump=$!
# 1 s under the controller, then 1 s of SYNC from cansend with no heartbeat (CAN only:
# a Modbus or OPC UA server process or a Zenoh runtime would only slow the guest down)
hilgw run --controller external --time-mode lockstep --can-interface socketcan \
  --can-channel vcan0 --socketcand-port 0 --modbus-port -1 --zenoh-listen off --opcua-port -1 \
  --start-speed-rpm 6500 --start-power-kw 12000 \
  --duration 2.0 --quiet --status-json status.json > gateway.txt 2>&1 &
gw=$!
for _ in $(seq 1 900); do
  grep -q "CAN endpoint on socketcan/vcan0" gateway.txt && break
  kill -0 "$gw" 2>/dev/null || break
  sleep 1
done
hilgw controller --dbc bench.dbc --interface socketcan --channel vcan0 --schedule 0:nominal \
  --duration 1.0 --lockstep-cycles 10 --sync-timeout 120 > controller.txt 2>&1
echo "controller exit $?" >> controller.txt
cansend vcan0 "$OUT_OF_RANGE"
cansend vcan0 "$WRONG_DLC"
for _ in $(seq 1 100); do cansend vcan0 "$SYNC_10"; done
for _ in $(seq 1 900); do
  kill -0 "$gw" 2>/dev/null || break
  sleep 1
done
kill -TERM "$gw" 2>/dev/null
wait "$gw"
echo "gateway exit $?" >> gateway.txt
sleep 1
kill "$dump"
echo done > finished
