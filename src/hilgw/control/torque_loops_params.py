"""The parameters of the loading devices' inner torque loops.

Kept apart from the equations,
:mod:`hilgw.control.torque_loops`, which the optional compiled build
(``HILGW_MYPYC=1 pip install .``) compiles with mypyc: pydantic models and dataclasses on
interpreted bases do not compile, so this module stays Python in every build.
"""

from __future__ import annotations

from pydantic import Field

from hilgw.schema import PositiveFloat, StrictModel


class TorqueLoopParams(StrictModel):
    """Tuning of the inner torque loop (gain per unit of relative torque error)."""

    kp: PositiveFloat = Field(0.6, description="actuator units per relative torque error")
    ti_s: PositiveFloat = 15.0
    torque_floor_knm: PositiveFloat = Field(1.0, description="normalises small demands")
