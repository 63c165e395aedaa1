"""Host side, before the VM: export the DBC and the bad frames cansend will inject."""

from __future__ import annotations

import sys
from pathlib import Path

from hilgw.endpoints.can.codec import FrameCodec
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile


def main(work: Path) -> None:
    artifacts = build_artifacts(load_profile())
    (work / "bench.dbc").write_text(dbc_text(artifacts.can))
    first = artifacts.can.frame(artifacts.can.params.command_base_id)
    names = [s.channel.name for s in first.signals]
    values = {"heartbeat": 200, "governor_mode": 1, "a_diz_deg": 65.0}  # 65 deg > 60 deg
    data = FrameCodec(first).encode([values.get(n, 0.0) for n in names], counter=9)
    lines = [
        f"OUT_OF_RANGE={first.frame_id:03X}#{data.hex().upper()}",
        f"WRONG_DLC={first.frame_id:03X}#0102",
        f"SYNC_10={artifacts.can.params.sync_id:03X}#0A00",
    ]
    (work / "inject.env").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
