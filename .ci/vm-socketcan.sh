#!/usr/bin/env bash
# Real SocketCAN in a VM (this kernel has no AF_CAN): boot Debian's kernel under QEMU/TCG
# with virtme-ng, the host filesystem as the guest root, and run there the gateway on
# vcan0 with the reference controller in another process, candump (can-utils) capturing
# and cansend injecting bad frames. The results are then checked on the host.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d /tmp/hilgw-vm.XXXXXX)
chmod 777 "$work"
kernel=$(ls /boot/vmlinuz-*-amd64 | sort -V | tail -n 1)
python=$(python3 -c 'import sys; print(sys.executable)')  # the guest's PATH lacks pyenv shims
echo "== SocketCAN VM test: kernel $kernel, results in $work"
python3 "$repo/.ci/vm/prepare.py" "$work"
started=$(date +%s)
timeout 2400 vng --run "$kernel" --disable-kvm --memory 1G --cpus 2 --rwdir="$work" \
  --exec "bash $repo/.ci/vm/guest.sh $work $python" </dev/null 2>&1 | cat || true
echo "== VM finished after $(( $(date +%s) - started )) s"
for f in gateway.txt controller.txt; do
  echo "--- $f"; tail -n 20 "$work/$f" 2>/dev/null || true
done
HILGW_VM_DIR="$work" python3 -m pytest -q -p no:cacheprovider "$repo/.ci/vm/test_vm_results.py"
