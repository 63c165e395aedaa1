"""An independent small simulator of the bench: the paper's eq. 7 engine on a Froude brake.

Written from the paper (Petrochenkov et al., Sustainability 2021, §4.2.1, eq. 7) and the
product brief's readings, not from hilgw's code: it imports nothing from ``hilgw.plant``,
``hilgw.control`` or ``hilgw.runtime``. Its parameters are plain numbers read from the
resolved profile's YAML mapping (:func:`params_from_profile`), or are a truth of its own
(:func:`independent.id_records.own_params`: other curves, for the identification tests);
the model and the integrator (classic fourth-order Runge-Kutta, :meth:`EngineSim.run`)
are this file's own.

What it models
--------------
* Gas generator, eq. 7 as printed::

      dA_DI/dt = (A_DIZ - A_DI)/T_DI;  G_FS = f1(A_DI);  dG_F/dt = (G_FS - G_F)/T_GF
      n_TS = f2(G_F);  dn_T/dt = (n_TS - n_T)/T_NT;   N_E = f3(n_T)

  f1..f3 are the profile's tables, interpolated by monotone cubic Hermite (PCHIP: the
  brief's reading of the paper's LabVIEW Hermite interpolation), held at their end values
  outside the table. The piecewise cubics come from scipy's ``PchipInterpolator`` and are
  evaluated here in plain Python (scipy's scalar call is too slow for an RK4 loop).
* Free turbine: the rotor energy balance J*w*dw/dt = N_E - M*w (the brief's reading of
  eq. 7's (N_E - N_G)/(T_NFR*n_FR) with T_NFR = J*(pi/30)^2, n in rpm, N in W), J the free
  turbine's inertia plus the brake rotor's, plus the imbalance-rate term dN_C in the
  printed order: dN_C is a first-order lag T_N of K_N*dP/dt/n_FR, P = N_E - M*w. It is
  realised without differentiating P numerically through w = dN_C - K_N*P/(T_N*n_FR),
  which obeys dw/dt = (-dN_C + K_N*P*(dn_FR/dt)/n_FR^2)/T_N exactly; a jump of P (a step
  of the brake's fill) then jumps dN_C by K_N*dP/(T_N*n_FR), the lag's impulse response.
  Speeds in the divisions are floored at ``n_floor_rpm`` (never reached in the tests).
* Brake: Froude's law M = k*n^2*(e + (1 - e)*fill) clipped at the brake's maximum torque
  and power, plus a constant bearing friction. Either its fill is held (a constant input
  the test may step), or the free-turbine speed is held (``hold="speed"``, an ideal speed
  loop: dn_FR/dt = 0), or the load power is held (``hold="power"``, a dynamometer's power
  loop: the absorbed power N_G follows its setpoint through a first-order lag
  ``power_lag_s`` and the torque is N_G/omega, omega floored at ``n_floor_rpm``; the
  brake's law and envelope are then not used, the loop is taken to stay inside them).
* Fuel cut (the large-signal behaviour the package's docstrings state, in my own, simpler
  form): the fuel shut-off sets G_FS = 0 without the regulator's lag. The free turbine's
  power is N_E = f3(n_T)*phi with phi = 1 at a fuel ratio rho = G_F/G_ss(n_T) >= 0.75,
  falling linearly to 0 at 0.45 (G_ss = f2^-1(n_T), floored at 0.02 kg/s); the flame goes
  out below rho = 0.3 and never relights. The gas generator follows eq. 7 while lit but
  never decelerates faster than its unfired drag, dn_T/dt >= -D; unlit dn_T/dt = -D with
  D = 2,000 rpm/s*(n_T/10,650 rpm)^2 + 60 rpm/s (compressor drag ~ n^2 as deceleration,
  bearing friction ending the run-down), the numbers the package's docstring states. (The
  package blends the lit rate toward -D with phi; this file does not: the difference is
  bounded, see the tests.) Its closed form is :func:`unfired_run_down_rpm`.
* Ambient: f2 and f3 are corrected (ISO) characteristics, applied through the similarity
  relations n_c = n/sqrt(theta), G_c = G/(delta*sqrt(theta)), N_c = N/(delta*sqrt(theta))
  (the brief's Table-2 reading; f1, the metering valve, does not see the ambient; the
  drag D scales with the inlet density, delta*c2*n_c^2).

Readings of the paper it takes (the brief's, section 2.1)
---------------------------------------------------------
* eq. 7's free-turbine line is the energy balance above, T_NFR = J*(pi/30)^2.
* The dN_C line, which as printed subtracts a power from a power rate, is the lagged
  derivative of the power imbalance (K_N = 0 switches it off); kept in the printed order,
  1/n_FR inside the lag (the package divides after the lag: a K_N*P*(dn/dt)/n^2 term apart).
* The static characteristics are PCHIP tables, not linear ones: the brief adopts PCHIP for
  the paper's Hermite interpolation, and linear tables would move the steady states by up
  to 6 rpm of n_T and the small-signal gain dN_E/dA_DI at nominal by 7.5 % (457 vs 494
  kW/deg), a difference of reading, not of model.
* Table 2's 5,630 rpm maximum mode is 6,730 rpm; Table 1's maximum row is at +5 °C.
* A fully cavitated brake keeps its empty windage: fill 0 in Froude's law.

What it leaves out
------------------
Start-up (starter, igniter, light-off, the off-design efficiency below idle), the free
turbine's power fall-off above its knee speed, the brake's valves, water balance,
hydroaccumulator, cavitation and heat, the governor (A_DIZ is an input, as in the governor's
angle mode), the loading-system controllers, protection, exhaust temperature and every
fault except the fuel cut.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from hilgw.profile.loader import resolve_profile

RPM = math.pi / 30.0  # rad/s per rpm
DEFAULT_PROFILE = Path(__file__).resolve().parents[2] / "device_profiles" / "gpu12-hydrobrake.yaml"
#: the large-signal numbers stated in hilgw/plant/gas_turbine.py's docstring (defaults the
#: profile may override under engine.gas_generator.large_signal)
LARGE_SIGNAL_DEFAULTS = {
    "combustion_full_ratio": 0.75,
    "combustion_zero_ratio": 0.45,
    "lean_blowout_ratio": 0.3,
    "min_steady_fuel_kg_s": 0.02,
    "drag_decel_rpm_s": 2000.0,
    "drag_reference_rpm": 10650.0,
    "friction_decel_rpm_s": 60.0,
    "flame_min_rpm": 800.0,
}


class Table:
    """y = f(x): PCHIP between the points, the end values held outside."""

    def __init__(self, xs: Sequence[float], ys: Sequence[float]) -> None:
        cubic = PchipInterpolator([float(v) for v in xs], [float(v) for v in ys])
        self.xs = [float(v) for v in xs]
        self.ys = [float(v) for v in ys]
        # per interval (a, b, c, d): y = ((a*h + b)*h + c)*h + d, h = x - x_k
        self._coef = [tuple(float(c) for c in col) for col in cubic.c.T]

    def __call__(self, x: float) -> float:
        # called four times per RK4 step: kept to one bisection and a Horner polynomial
        xs = self.xs
        if x <= xs[0]:
            return self.ys[0]
        if x >= xs[-1]:
            return self.ys[-1]
        k = bisect_right(xs, x) - 1  # xs[0] < x < xs[-1]: an interval of the table
        a, b, c, d = self._coef[k]
        h = x - xs[k]
        return ((a * h + b) * h + c) * h + d

    def inverse(self, y: float) -> float:
        """The x with f(x) = y (the table rises), by Brent's method."""
        if y <= self.ys[0]:
            return self.xs[0]
        if y >= self.ys[-1]:
            return self.xs[-1]
        return float(brentq(lambda x: self(x) - y, self.xs[0], self.xs[-1], xtol=1e-12))


class InverseTable:
    """x = f^-1(y) of a rising :class:`Table`, tabulated densely and linearly interpolated
    (cheap enough for every right-hand side; error < 1e-6 of the range). The lookup is
    numpy's interp formula in plain Python: numpy's scalar call costs five times more."""

    def __init__(self, table: Table, points: int = 4000) -> None:
        self._xs = [float(x) for x in np.linspace(table.xs[0], table.xs[-1], points + 1)]
        self._ys = [table(x) for x in self._xs]
        self._slopes = [
            (x1 - x0) / (y1 - y0) if y1 > y0 else 0.0
            for x0, x1, y0, y1 in zip(self._xs, self._xs[1:], self._ys, self._ys[1:], strict=False)
        ]

    def __call__(self, y: float) -> float:
        ys = self._ys
        if y <= ys[0]:
            return self._xs[0]  # the end values held outside
        if y >= ys[-1]:
            return self._xs[-1]
        k = bisect_right(ys, y) - 1
        return self._slopes[k] * (y - ys[k]) + self._xs[k]


@dataclass(frozen=True)
class Params:
    """Every number the simulator uses (SI-ish units as named)."""

    t_di_s: float
    t_gf_s: float
    t_nt_s: float
    a_di_max_deg: float
    f1: Table  # deg -> kg/s
    f2: Table  # kg/s -> rpm
    f3: Table  # rpm -> kW
    inertia_kg_m2: float  # free turbine + brake rotor
    k_n: float  # rpm^2/W
    t_n_s: float
    n_floor_rpm: float
    brake_k_nm_per_rpm2: float
    brake_empty_share: float
    brake_max_torque_nm: float
    brake_max_power_w: float
    brake_friction_nm: float
    combustion_full_ratio: float
    combustion_zero_ratio: float
    lean_blowout_ratio: float
    min_steady_fuel_kg_s: float
    drag_decel_rpm_s: float
    drag_reference_rpm: float
    friction_decel_rpm_s: float
    flame_min_rpm: float
    ambient_c: float = 15.0
    ambient_kpa: float = 101.325

    @property
    def speed_factor(self) -> float:
        """Physical per corrected speed, sqrt(theta), theta = T/288.15 K."""
        return math.sqrt((self.ambient_c + 273.15) / 288.15)

    @property
    def flow_factor(self) -> float:
        """Physical per corrected fuel flow and power, delta*sqrt(theta)."""
        return self.ambient_kpa / 101.325 * self.speed_factor


def params_from_data(data: dict[str, Any]) -> Params:
    """:class:`Params` from a resolved profile mapping (the YAML as a dict)."""
    gg = data["engine"]["gas_generator"]
    ft = data["engine"]["free_turbine"]
    brake = data["loading_device"]
    large = {**LARGE_SIGNAL_DEFAULTS, **(gg.get("large_signal") or {})}

    def table(name: str) -> Table:
        return Table(gg[name]["x"], gg[name]["y"])

    return Params(
        t_di_s=float(gg["t_di_s"]),
        t_gf_s=float(gg["t_gf_s"]),
        t_nt_s=float(gg["t_nt_s"]),
        a_di_max_deg=float(gg["a_di_max_deg"]),
        f1=table("f1_fuel_flow"),
        f2=table("f2_gas_generator_speed"),
        f3=table("f3_available_power"),
        inertia_kg_m2=float(ft["inertia_kg_m2"]) + float(brake["rotor_inertia_kg_m2"]),
        k_n=float(ft.get("k_n", 0.0)),
        t_n_s=float(ft.get("t_n_s", 0.5)),
        n_floor_rpm=float(ft.get("n_floor_rpm", 300.0)),
        brake_k_nm_per_rpm2=float(brake["torque_coefficient_nm_per_rpm2"]),
        brake_empty_share=float(brake["empty_torque_share"]),
        brake_max_torque_nm=1000.0 * float(brake["max_torque_knm"]),
        brake_max_power_w=1000.0 * float(brake["max_power_kw"]),
        brake_friction_nm=float(brake["friction_nm"]),
        ambient_c=float(data.get("ambient", {}).get("temperature_c", 15.0)),
        ambient_kpa=float(data.get("ambient", {}).get("pressure_kpa", 101.325)),
        **{key: float(value) for key, value in large.items() if key in LARGE_SIGNAL_DEFAULTS},
    )


def params_from_profile(path: Path = DEFAULT_PROFILE) -> Params:
    """:class:`Params` of a profile file (its ``extends`` chain merged)."""
    return params_from_data(resolve_profile(path).data)


def brake_torque_nm(p: Params, n_rpm: float, fill: float) -> float:
    """Froude's law clipped by the envelope, plus bearing friction (0 at rest)."""
    if n_rpm <= 0.0:
        return 0.0
    water = p.brake_k_nm_per_rpm2 * n_rpm * n_rpm
    water *= p.brake_empty_share + (1.0 - p.brake_empty_share) * fill
    water = min(water, p.brake_max_torque_nm, p.brake_max_power_w / (n_rpm * RPM))
    return water + p.brake_friction_nm


def fill_for_torque(p: Params, n_rpm: float, torque_nm: float) -> float:
    """The fill at which the brake absorbs ``torque_nm`` at ``n_rpm`` (inside the envelope)."""
    full = p.brake_k_nm_per_rpm2 * n_rpm * n_rpm
    water = torque_nm - p.brake_friction_nm
    return (water / full - p.brake_empty_share) / (1.0 - p.brake_empty_share)


def _drag_coefficient(p: Params) -> float:
    """c2 of D = c2*n^2 + c0 in physical rpm: delta*c2_ISO*(n/sqrt(theta))^2."""
    theta = p.speed_factor**2
    return p.ambient_kpa / 101.325 * p.drag_decel_rpm_s / p.drag_reference_rpm**2 / theta


def unfired_run_down_rpm(p: Params, n0_rpm: float, t_s: float) -> float:
    """Closed form of dn/dt = -(c2*n^2 + c0), n(0) = n0: n = sqrt(c0/c2)*tan(atan(n0*
    sqrt(c2/c0)) - sqrt(c0*c2)*t), 0 once stopped."""
    c2 = _drag_coefficient(p)
    c0 = p.friction_decel_rpm_s
    phase = math.atan(n0_rpm * math.sqrt(c2 / c0)) - math.sqrt(c0 * c2) * t_s
    return math.sqrt(c0 / c2) * math.tan(phase) if phase > 0.0 else 0.0


def unfired_stop_time_s(p: Params, n0_rpm: float) -> float:
    """When :func:`unfired_run_down_rpm` reaches 0."""
    c2 = _drag_coefficient(p)
    c0 = p.friction_decel_rpm_s
    return math.atan(n0_rpm * math.sqrt(c2 / c0)) / math.sqrt(c0 * c2)


@dataclass(frozen=True)
class Steady:
    """A steady operating point: the gas generator's states and the brake's fill."""

    a_di_deg: float
    g_f_kg_s: float
    n_t_rpm: float
    n_fr_rpm: float
    fill: float


def steady_state(p: Params, speed_rpm: float, power_kw: float) -> Steady:
    """Eq. 7 at rest: N_E = f3(n_T), n_T = f2(G_F), G_F = f1(A_DI) inverted in turn, and
    the fill at which the brake absorbs N_E at ``speed_rpm``."""
    sf, ff = p.speed_factor, p.flow_factor
    n_t = p.f3.inverse(power_kw / ff) * sf
    g_f = p.f2.inverse(n_t / sf) * ff
    a_di = p.f1.inverse(g_f)
    torque = 1000.0 * power_kw / (speed_rpm * RPM)
    return Steady(a_di, g_f, n_t, speed_rpm, fill_for_torque(p, speed_rpm, torque))


Sample = dict[str, float]
#: what holds the free turbine: the brake's fill (a constant input), an ideal speed loop,
#: or a power loop (the absorbed power lags its setpoint)
Hold = Literal["fill", "speed", "power"]
# state vector: A_DI, G_F, n_T, n_FR, w (the dN_C realisation), fill, N_G [W] (power hold)
A, G, NT, NFR, W, FILL, PG = range(7)


class EngineSim:
    """The simulator: set :attr:`a_diz_deg`, :attr:`fuel_on`, the fill (:meth:`set_fill`)
    or the power setpoint (:meth:`set_power_kw`, ``hold="power"``), then :meth:`run`.

    With ``hold="power"`` the absorbed power starts at the engine's power at ``start`` (a
    balanced start) and follows the setpoint with the lag ``power_lag_s``."""

    def __init__(
        self, p: Params, start: Steady, hold: Hold = "fill", power_lag_s: float = 1.0
    ) -> None:
        self.p = p
        self.hold = hold
        self.power_lag_s = power_lag_s
        self.a_diz_deg = start.a_di_deg
        self.fuel_on = True
        self.lit = True
        self.time_s = 0.0
        self._g_ss = InverseTable(p.f2)
        self._c2 = _drag_coefficient(p)
        self._sf = p.speed_factor
        self._ff = p.flow_factor
        self.state = [
            *(start.a_di_deg, start.g_f_kg_s, start.n_t_rpm),
            *(start.n_fr_rpm, 0.0, start.fill, 0.0),
        ]
        self.state[PG] = self.power_w(self.state)
        self.power_setpoint_w = self.state[PG]

    # -- the equations --

    def _drag(self, n_t: float) -> float:
        return self._c2 * n_t * n_t + self.p.friction_decel_rpm_s if n_t > 0.0 else 0.0

    def fuel_ratio(self, x: Sequence[float]) -> float:
        """rho = G_F / G_ss(n_T)."""
        g_ss = max(self._g_ss(x[NT] / self._sf), self.p.min_steady_fuel_kg_s) * self._ff
        return x[G] / g_ss

    def power_w(self, x: Sequence[float]) -> float:
        """N_E: f3(n_T) times the combustion factor phi of the fuel ratio (0 unlit)."""
        if not self.lit:
            return 0.0
        p = self.p
        phi = (self.fuel_ratio(x) - p.combustion_zero_ratio) / (
            p.combustion_full_ratio - p.combustion_zero_ratio
        )
        return 1000.0 * p.f3(x[NT] / self._sf) * self._ff * min(max(phi, 0.0), 1.0)

    def load_torque_nm(self, x: Sequence[float]) -> float:
        """The torque the loading system absorbs: the brake's at its fill, or N_G/omega."""
        if self.hold == "power":
            return x[PG] / (max(x[NFR], self.p.n_floor_rpm) * RPM)
        return brake_torque_nm(self.p, x[NFR], x[FILL])

    def rates(self, x: Sequence[float]) -> list[float]:
        p = self.p
        a_diz = min(max(self.a_diz_deg, 0.0), p.a_di_max_deg)
        g_fs = p.f1(x[A]) if self.fuel_on else 0.0
        drag = self._drag(x[NT])
        if self.lit:
            n_ts = p.f2(x[G] / self._ff) * self._sf
            dn_t = max((n_ts - x[NT]) / p.t_nt_s, -drag)
        else:
            dn_t = -drag
        if x[NT] <= 0.0 and dn_t < 0.0:
            dn_t = 0.0
        n_e = self.power_w(x)
        n_fr = x[NFR]
        n_eff = max(n_fr, p.n_floor_rpm)
        torque = self.load_torque_nm(x)
        imbalance = n_e - torque * n_fr * RPM  # P = N_E - N_G
        d_nc = x[W] + p.k_n * imbalance / (p.t_n_s * n_eff)
        if self.hold == "speed":
            dn_fr = 0.0
        else:
            # J*w*dw/dt = N_E - M*w, in rpm/s, plus dN_C
            dn_fr = (n_e / (n_eff * RPM) - torque) / (p.inertia_kg_m2 * RPM) + d_nc
            if n_fr <= 0.0 and dn_fr < 0.0:
                dn_fr = 0.0
        dw = (-d_nc + p.k_n * imbalance * dn_fr / (n_eff * n_eff)) / p.t_n_s
        return [
            (a_diz - x[A]) / p.t_di_s,
            (g_fs - x[G]) / p.t_gf_s,
            dn_t,
            dn_fr,
            dw,
            0.0,
            (self.power_setpoint_w - x[PG]) / self.power_lag_s if self.hold == "power" else 0.0,
        ]

    def imbalance_rate_term(self, x: Sequence[float]) -> float:
        """dN_C at ``x`` in rpm/s."""
        p = self.p
        n_eff = max(x[NFR], p.n_floor_rpm)
        imbalance = self.power_w(x) - self.load_torque_nm(x) * x[NFR] * RPM
        return x[W] + p.k_n * imbalance / (p.t_n_s * n_eff)

    # -- integration --

    def _rk4(self, dt: float) -> None:
        x = self.state
        k1 = self.rates(x)
        k2 = self.rates([v + 0.5 * dt * d for v, d in zip(x, k1, strict=True)])
        k3 = self.rates([v + 0.5 * dt * d for v, d in zip(x, k2, strict=True)])
        k4 = self.rates([v + dt * d for v, d in zip(x, k3, strict=True)])
        new = [
            v + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
            for v, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
        ]
        for k in (A, G, NT, NFR):
            new[k] = max(new[k], 0.0)
        self.state = new
        if self.lit and (
            self.fuel_ratio(new) < self.p.lean_blowout_ratio
            or new[NT] < self.p.flame_min_rpm * self._sf
        ):
            self.lit = False  # blown out; nothing relights it

    def sample(self) -> Sample:
        x = self.state
        torque = self.load_torque_nm(x)
        return {
            "t_s": self.time_s,
            "a_di_deg": x[A],
            "g_f_kg_s": x[G],
            "n_t_rpm": x[NT],
            "n_e_kw": self.power_w(x) / 1000.0,
            "n_fr_rpm": x[NFR],
            "torque_knm": torque / 1000.0,
            "fill": x[FILL],
        }

    def step(self, dt_s: float) -> None:
        """One RK4 step of ``dt_s`` (the caller keeps :attr:`time_s`)."""
        self._rk4(dt_s)

    def run(self, duration_s: float, dt_s: float = 1e-3, every: int = 10) -> list[Sample]:
        """Integrate ``duration_s``; a sample every ``every`` steps, the first at the start."""
        samples = [self.sample()]
        steps = round(duration_s / dt_s)
        start = self.time_s
        for k in range(1, steps + 1):
            self._rk4(dt_s)
            self.time_s = start + k * dt_s
            if k % every == 0:
                samples.append(self.sample())
        return samples

    def set_fill(self, fill: float) -> None:
        """Step the brake's fill (a torque step at the present speed)."""
        state = list(self.state)
        state[FILL] = fill
        self.state = state

    def set_power_kw(self, power_kw: float) -> None:
        """Step the power loop's setpoint (``hold="power"``; elsewhere it would do nothing)."""
        if self.hold != "power":
            raise ValueError(f"set_power_kw needs hold='power', this simulator holds {self.hold}")
        self.power_setpoint_w = 1000.0 * power_kw
