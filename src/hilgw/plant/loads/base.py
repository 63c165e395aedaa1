"""The interface every loading device implements.

Shaft speed and the device's commands go in; the absorbed torque and the device's own
measurable quantities come out. A device owns a contiguous slice of the plant's state
vector, ``x[i:i+len(state_names)]``, and writes the rates of those states.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

RPM_TO_RAD_S = math.pi / 30.0


def coulomb_friction_nm(friction_nm: float, n_rpm: float, smoothing_rpm: float) -> float:
    """Bearing and seal friction, linear below ``smoothing_rpm`` so it vanishes at rest."""
    if n_rpm >= smoothing_rpm:
        return friction_nm
    return friction_nm * n_rpm / smoothing_rpm if n_rpm > 0.0 else 0.0


def first_order(target: float, value: float, time_constant_s: float, rate_limit: float) -> float:
    """Rate of a first-order actuator lag with a rate limit (units per second)."""
    rate = (target - value) / time_constant_s
    if rate > rate_limit:
        return rate_limit
    if rate < -rate_limit:
        return -rate_limit
    return rate


class LoadingDevice(ABC):
    """A loading device on the free-turbine shaft."""

    #: names of the device's states, in the order of its slice of the state vector
    state_names: tuple[str, ...] = ()
    #: names of the commands the device accepts (attributes of ``self.commands``)
    command_names: tuple[str, ...] = ()

    @property
    @abstractmethod
    def inertia_kg_m2(self) -> float:
        """Inertia the device adds to the free-turbine shaft, referred to that shaft."""

    @property
    @abstractmethod
    def min_time_constant_s(self) -> float:
        """Smallest time constant of the device's dynamics (bounds the solver step)."""

    @abstractmethod
    def initial_state(self) -> list[float]:
        """The device's states at standstill, empty and unexcited."""

    @abstractmethod
    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        """Write the device's state rates into ``dx`` and return the absorbed torque in N*m.

        The torque is referred to the free-turbine shaft and includes the device's
        friction, so the shaft's energy balance is N_E = N_G exactly in steady state.
        """

    @abstractmethod
    def clamp(self, x: list[float], i: int) -> None:
        """Keep the device's states inside their physical range after a solver step."""

    @abstractmethod
    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        """The device's measurable quantities, keyed with units (e.g. ``fill``, ``..._kpa``)."""

    @abstractmethod
    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        """States (and, as a side effect, commands) that absorb ``torque_nm`` at ``n_fr_rpm``.

        Raises :class:`~hilgw.errors.OperatingPointError` when the device cannot.
        """
