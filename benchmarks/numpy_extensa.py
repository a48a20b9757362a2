"""The ExtenSA plant in vectorised NumPy: what a researcher would write instead of softpneu.

A port of softpneu's ExtenSA physics (docs/extensa.md, docs/pneumatics.md), vectorised over N
envs stepped in lockstep, with the same model and the same integrator:

- pneumatics: ideal +200 kPa supply and −90 kPa vacuum, 12 on-off valves with PWM at 350 Hz,
  the minimum-pulse rule, opening/closing dead times, the 2 m tubes' transport delay, volume
  and resistance (ISO 6358 conductances in series), the reverse lift of shut poppets, the
  chambers' Richer–Hurmuzlu gas law; the 1 kHz deadzone controller reading the pressure
  sensors (sample rate, delay, bias and quantisation; noise is drawn from NumPy's generator,
  so only noise-free runs can match softpneu);
- mechanics: three constant-curvature sections of six bellows segments (nonlinear spring with
  hard limits, damping, two creep branches, the loss branch tuned to the first mode, two
  Maxwell-slip elements), gravity through the exact chain kinematics; the pose-dependent mass
  matrix of the lumped points and the hooked payload's pendulum, with the velocity-product
  terms, and the hand's smoothstep hand-over at payload events;
- integration: Heun on the coupled gas–arm state at the 0.5 ms substep, valve open fractions
  exact over each substep, creep and slip advanced after each substep; reset to the static
  equilibrium by damped Newton.

The port has the rig's earlier pneumatic chain, the tube as a delay plus a series conductance
and the gas with fixed polytropic exponents; the rig now ships the segmented line and the
chamber heat transfer (`tube.model = "segmented"`, `chamber.thermal_model = "heat_transfer"`),
which are not ported, so `--check` runs softpneu on the earlier chain (`EARLIER_CHAIN`) and
the throughput rows compare the earlier chain's cost. The port integrates the mechanics with
Heun at the substep, as softpneu's reference does (`sim.mechanics = "heun"`); the rig ships the
linearly implicit step (docs/integration.md), which is not ported.

Not ported (softpneu has them; the comparison does not use them): the IMU, wire, force and
cable sensors (the check compares ground truth), tip-force pulses, material drift, finite
reservoirs and pumps, proportional valves (the BHA), tasks and rewards, domain randomisation,
and the manufacturing spread's ChaCha8 draws (the spread factors can be passed in; the check
sets the spread to zero on both sides).

    .venv/bin/python benchmarks/numpy_extensa.py --check      # trajectory vs softpneu
    .venv/bin/python benchmarks/numpy_extensa.py --time 1024  # env-steps/s at N = 1024
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np

R_AIR = 287.05  # J/(kg K)
RHO0_ANR = 1.185  # kg/m³, ISO 6358 reference density
T0_ANR = 293.15  # K
REVERSE_LIFT_PA = 5e3

# Every parameter the port reads, by softpneu's dotted field path, with softpneu's default
# (`softpneu check scenarios/extensa.toml`; docs/extensa.md, docs/pneumatics.md). The Python
# test checks these against the documentation tables, which softpneu checks against its code.
DEFAULTS: dict[str, float] = {  # the generic defaults; RIG below has what extensa.toml changes
    "sim.substep_s": 0.0005,
    "sim.control_period_s": 0.01,
    "atmosphere.pressure_kpa_abs": 101.325,
    "atmosphere.temperature_k": 293.15,
    "supply.pressure_kpa": 200.0,
    "vacuum.pressure_kpa": -90.0,
    "valve.sonic_conductance_dm3_s_bar": 0.3,
    "valve.critical_ratio": 0.3,
    "valve.linear_ratio": 0.999,
    "valve.open_delay_s": 0.0015,
    "valve.close_delay_s": 0.001,
    "valve.max_switching_hz": 350.0,
    "valve.min_pulse_s": 0.0003,
    "valve.reverse_crack_kpa": 2.0,
    "tube.length_m": 2.0,
    "tube.inner_diameter_mm": 4.0,
    "tube.friction_factor": 0.032,
    "tube.speed_of_sound_m_s": 343.0,
    "chamber.dead_volume_ml": 20.0,
    "chamber.initial_pressure_kpa": 0.0,
    "chamber.k_in": 1.4,
    "chamber.k_out": 1.0,
    "chamber.k_volume": 1.2,
    "controller.rate_hz": 1000.0,
    "controller.deadzone_kpa": 2.0,
    "controller.gain_duty_per_kpa": 0.05,
    "controller.min_duty": 0.3,
    "controller.max_duty": 1.0,
    "pressure_sensor.rate_hz": 1000.0,
    "pressure_sensor.delay_s": 0.0,
    "pressure_sensor.noise_std_kpa": 0.3,
    "pressure_sensor.bias_kpa": 0.0,
    "pressure_sensor.quantum_kpa": 0.1,
    "arm.sections": 3,
    "arm.bellows_per_section": 6,
    "arm.radius_m": 0.07,
    "arm.free_length_m": 0.4,
    "arm.effective_area_cm2": 16.6,
    "arm.stiffness_compression_n_m": 540.0,
    "arm.stiffness_extension_n_m": 5000.0,
    "arm.stiffening_onset_m": 0.04,
    "arm.stiffening_width_m": 0.04,
    "arm.min_length_m": 0.1,
    "arm.max_length_m": 0.55,
    "arm.limit_stiffness_n_m": 3000.0,
    "arm.limit_width_m": 0.005,
    "arm.damping_n_s_m": 1.1,
    "arm.loss_factor": 0.1,
    "arm.creep_fast_stiffness_n_m": 60.0,
    "arm.creep_fast_time_s": 1.5,
    "arm.creep_slow_stiffness_n_m": 40.0,
    "arm.creep_slow_time_s": 15.0,
    "arm.slip_stiffness_n_m": 250.0,
    "arm.slip_force_small_n": 0.7,
    "arm.slip_force_large_n": 2.0,
    "arm.tip_plate_mass_kg": 0.25,
    "arm.constraint_plate_mass_kg": 0.03,
    "arm.bellows_mass_kg": 0.06,
    "arm.plate_radius_m": 0.1,
    "arm.gravity_m_s2": 9.80665,
    "payload.mass_kg": 0.0,
    "payload.offset_m": 0.08,
    "payload.cable_length_m": 0.05,
    "payload.swing_damping_ratio": 0.02,
    "payload.attach_s": 0.5,
}


# ---------------------------------------------------------------------------------------------
# Constant-curvature kinematics (Webster & Jones 2010), vectorised over a leading axis.


def cc_funcs(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """f1 = sin α/α, f2 = (1 − cos α)/α² and their derivatives in s = α² (series near 0)."""
    small = s < 1e-2
    ss = np.where(small, 1.0, s)
    a = np.sqrt(ss)
    sn, cs = np.sin(a), np.cos(a)
    f1 = np.where(small, 1.0 - s / 6.0 * (1.0 - s / 20.0 * (1.0 - s / 42.0 * (1.0 - s / 72.0))), sn / a)
    f2 = np.where(small, 0.5 - s / 24.0 * (1.0 - s / 30.0 * (1.0 - s / 56.0 * (1.0 - s / 90.0))), (1.0 - cs) / ss)
    d1 = np.where(small, -1.0 / 6.0 + s / 60.0 - s * s / 1680.0 + s * s * s / 90720.0, (a * cs - sn) / (2.0 * a * ss))
    d2 = np.where(
        small,
        -1.0 / 24.0 + s / 360.0 - s * s / 13440.0 + s * s * s / 907200.0,
        (0.5 * a * sn - (1.0 - cs)) / (ss * ss),
    )
    return f1, f2, d1, d2


def section_kin(ln: np.ndarray, u: np.ndarray, v: np.ndarray, derivatives: bool = True):
    """Rotation r (…,3,3), end point p (…,3) and, if asked, dp (…,3[l,u,v],3) and dr (…,2,3,3)."""
    s = u * u + v * v
    f1, f2, d1, d2 = cc_funcs(s)
    r = np.empty(u.shape + (3, 3))
    r[..., 0, 0] = 1.0 - f2 * u * u
    r[..., 0, 1] = -f2 * u * v
    r[..., 0, 2] = f1 * u
    r[..., 1, 0] = -f2 * u * v
    r[..., 1, 1] = 1.0 - f2 * v * v
    r[..., 1, 2] = f1 * v
    r[..., 2, 0] = -f1 * u
    r[..., 2, 1] = -f1 * v
    r[..., 2, 2] = 1.0 - f2 * s
    p = np.stack([ln * f2 * u, ln * f2 * v, ln * f1], axis=-1)
    if not derivatives:
        return r, p
    f1u, f2u, f1v, f2v = 2.0 * u * d1, 2.0 * u * d2, 2.0 * v * d1, 2.0 * v * d2
    dp = np.empty(u.shape + (3, 3))
    dp[..., 0, :] = np.stack([f2 * u, f2 * v, f1], axis=-1)
    dp[..., 1, :] = np.stack([ln * (f2 + f2u * u), ln * f2u * v, ln * f1u], axis=-1)
    dp[..., 2, :] = np.stack([ln * f2v * u, ln * (f2 + f2v * v), ln * f1v], axis=-1)
    dr = np.empty(u.shape + (2, 3, 3))
    dr[..., 0, 0, 0] = -2.0 * f2 * u - f2u * u * u
    dr[..., 0, 0, 1] = -f2 * v - f2u * u * v
    dr[..., 0, 0, 2] = f1 + f1u * u
    dr[..., 0, 1, 0] = -f2 * v - f2u * u * v
    dr[..., 0, 1, 1] = -f2u * v * v
    dr[..., 0, 1, 2] = f1u * v
    dr[..., 0, 2, 0] = -f1 - f1u * u
    dr[..., 0, 2, 1] = -f1u * v
    dr[..., 0, 2, 2] = -2.0 * f2 * u - f2u * s
    dr[..., 1, 0, 0] = -f2v * u * u
    dr[..., 1, 0, 1] = -f2 * u - f2v * u * v
    dr[..., 1, 0, 2] = f1v * u
    dr[..., 1, 1, 0] = -f2 * u - f2v * u * v
    dr[..., 1, 1, 1] = -2.0 * f2 * v - f2v * v * v
    dr[..., 1, 1, 2] = f1 + f1v * v
    dr[..., 1, 2, 0] = -f1v * u
    dr[..., 1, 2, 1] = -f1 - f1v * v
    dr[..., 1, 2, 2] = -2.0 * f2 * v - f2v * s
    return r, p, dp, dr


def ramp(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """C¹ ramp: 0 for x ≤ 0, x²/2w on [0, w], x − w/2 beyond."""
    return np.where(x <= 0.0, 0.0, np.where(x < w, x * x / (2.0 * w), x - 0.5 * w))


def quantise(x: np.ndarray, q: float) -> np.ndarray:
    """Rounds to the quantum half away from zero (Rust's f64::round)."""
    if q <= 0.0:
        return x
    k = x / q
    return np.copysign(np.floor(np.abs(k) + 0.5), k) * q


@dataclass
class Seg:
    """Per-segment laws, arrays of shape (sections, bellows)."""

    k_c: np.ndarray
    k_e: np.ndarray
    x_k: np.ndarray
    w_t: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    k_lim: np.ndarray
    w_l: np.ndarray
    l0: np.ndarray
    area: np.ndarray
    damping: np.ndarray
    creep_k: np.ndarray  # (s, nb, 2)
    loss_k: np.ndarray
    slip_k: np.ndarray
    slip_f: np.ndarray  # (s, nb, 2)


class ExtensaNumpy:
    """N ExtenSA plants stepped in lockstep; actions are pressure setpoints in kPa gauge (N, 6).

    `params` overrides DEFAULTS by dotted path; `payload_events` is a list of (t_s, mass_kg);
    `spread` optionally gives each bellows' (stiffness factor, area factor, free-length offset m)
    as three arrays of 6 (softpneu draws them from `arm.spread_seed`; default: no spread).
    """

    def __init__(
        self,
        num_envs: int,
        params: dict[str, float] | None = None,
        payload_events: list[tuple[float, float]] | None = None,
        spread: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        seed: int = 0,
    ):
        p = dict(DEFAULTS) | RIG
        for k, v in (params or {}).items():
            if k not in p:
                raise KeyError(f"the NumPy port has no parameter {k}")
            p[k] = float(v)
        self.p = p
        self.n_envs = num_envs
        self.rng = np.random.default_rng(seed)
        # Time grid.
        self.h = p["sim.substep_s"]
        self.substeps = int(round(p["sim.control_period_s"] / self.h))
        # Gas and sources.
        self.p_atm = p["atmosphere.pressure_kpa_abs"] * 1e3
        self.t_gas = p["atmosphere.temperature_k"]
        self.rt = R_AIR * self.t_gas
        self.p_supply = self.p_atm + p["supply.pressure_kpa"] * 1e3
        self.p_vacuum = self.p_atm + p["vacuum.pressure_kpa"] * 1e3
        self.k_in, self.k_out, self.k_vol = p["chamber.k_in"], p["chamber.k_out"], p["chamber.k_volume"]
        # Tube: delay L/c, volume, equivalent conductance C = A √((1 − b) D/(R T f L)) / ρ0.
        b = p["valve.critical_ratio"]
        d = p["tube.inner_diameter_mm"] * 1e-3
        length = p["tube.length_m"]
        area = math.pi * d * d / 4.0
        if length > 0.0:
            tube_delay = length / p["tube.speed_of_sound_m_s"]
            tube_volume = area * length
            c_tube = (
                area * math.sqrt((1.0 - b) * d / (R_AIR * self.t_gas * p["tube.friction_factor"] * length)) / RHO0_ANR
            )
        else:
            tube_delay, tube_volume, c_tube = 0.0, 0.0, math.inf
        c_valve = p["valve.sonic_conductance_dm3_s_bar"] * 1e-3 / 1e5
        # ISO 6358 conductances in series: 1/C² = Σ 1/C_i².
        self.c_flow = 1.0 / math.sqrt(1.0 / (c_valve * c_valve) + 1.0 / (c_tube * c_tube))
        self.b = b
        self.r_lin = p["valve.linear_ratio"]
        x = (self.r_lin - b) / (1.0 - b)
        self.phi_lin = math.sqrt(max(1.0 - x * x, 0.0))
        self.flow_k = self.c_flow * RHO0_ANR * math.sqrt(T0_ANR / self.t_gas)
        self.crack = p["valve.reverse_crack_kpa"] * 1e3
        self.v_dead = p["chamber.dead_volume_ml"] * 1e-6 + tube_volume
        # PWM timing at the chamber.
        self.period = 1.0 / p["valve.max_switching_hz"]
        self.min_pulse = p["valve.min_pulse_s"]
        self.on_delay = p["valve.open_delay_s"] + tube_delay
        self.off_delay = p["valve.close_delay_s"] + tube_delay
        self.hist = int(math.ceil((max(self.off_delay, self.on_delay) + self.h) / self.period)) + 3
        # Controller and pressure sensor.
        self.tick = 1.0 / p["controller.rate_hz"]
        self.deadzone = p["controller.deadzone_kpa"] * 1e3
        self.gain = p["controller.gain_duty_per_kpa"] * 1e-3
        self.min_duty, self.max_duty = p["controller.min_duty"], p["controller.max_duty"]
        self.s_rate = p["pressure_sensor.rate_hz"]
        self.s_delay = p["pressure_sensor.delay_s"]
        self.s_noise = p["pressure_sensor.noise_std_kpa"] * 1e3
        self.s_bias = p["pressure_sensor.bias_kpa"] * 1e3
        self.s_quantum = p["pressure_sensor.quantum_kpa"] * 1e3
        self.s_cap = int(math.ceil(self.s_delay * self.s_rate)) + 2
        self._build_arm(spread)
        self.payload_events = sorted(payload_events or [])
        self.reset()

    # ---- the arm's derived model -------------------------------------------------------------

    def _build_arm(self, spread):
        p = self.p
        s, nb = int(p["arm.sections"]), int(p["arm.bellows_per_section"])
        self.s, self.nb, self.nq = s, nb, 3 * s
        scale = float(s)  # every chamber's bellows spans all sections
        if spread is None:
            fk, fa, dl = np.ones(nb), np.ones(nb), np.zeros(nb)
        else:
            fk, fa, dl = (np.asarray(x, dtype=float) for x in spread)
        fk, fa = np.maximum(fk, 0.2), np.maximum(fa, 0.2)
        ones = np.ones((s, nb))
        l0 = (p["arm.free_length_m"] + dl) / scale * ones
        k_lim = scale * p["arm.limit_stiffness_n_m"] * ones
        self.seg = Seg(
            k_c=scale * fk * p["arm.stiffness_compression_n_m"] * ones,
            k_e=scale * fk * p["arm.stiffness_extension_n_m"] * ones,
            x_k=p["arm.stiffening_onset_m"] / scale * ones,
            w_t=p["arm.stiffening_width_m"] / scale * ones,
            x_min=p["arm.min_length_m"] / scale - l0,
            x_max=p["arm.max_length_m"] / scale - l0,
            k_lim=k_lim,
            w_l=p["arm.limit_width_m"] / scale * ones,
            l0=l0,
            area=fa * p["arm.effective_area_cm2"] * 1e-4 * ones,
            damping=scale * p["arm.damping_n_s_m"] * ones,
            creep_k=np.stack(
                [
                    scale * fk * p["arm.creep_fast_stiffness_n_m"] * ones,
                    scale * fk * p["arm.creep_slow_stiffness_n_m"] * ones,
                ],
                axis=-1,
            ),
            loss_k=np.zeros((s, nb)),
            slip_k=scale * p["arm.slip_stiffness_n_m"] * ones,
            slip_f=np.stack([p["arm.slip_force_small_n"] * ones, p["arm.slip_force_large_n"] * ones], axis=-1),
        )
        th = 2.0 * math.pi * np.arange(nb) / nb
        radius = p["arm.radius_m"]
        # λ = l − a u − b v with (a, b) = R (cos θ, sin θ).
        self.ga = radius * np.cos(th) * np.ones((s, 1))
        self.gb = radius * np.sin(th) * np.ones((s, 1))
        self.m_end = np.array(
            [
                (p["arm.tip_plate_mass_kg"] if k + 1 == s else p["arm.constraint_plate_mass_kg"])
                + nb * p["arm.bellows_mass_kg"] / scale
                for k in range(s)
            ]
        )
        self.g = p["arm.gravity_m_s2"]
        self.offset = p["payload.offset_m"]
        self.cable = p["payload.cable_length_m"]
        self.swing_zeta = p["payload.swing_damping_ratio"]
        self.attach = p["payload.attach_s"]
        tau = np.array([p["arm.creep_fast_time_s"], p["arm.creep_slow_time_s"]])
        self.creep_tau = tau
        self.creep_decay = np.exp(-self.h / tau)
        # Lumped points: per section end the centre (bellows mass) and the plate's three ring
        # points of radius r/√2 (the thin disc's inertia tensor).
        a = p["arm.plate_radius_m"] / math.sqrt(2.0)
        self.points = []  # (end, rho, mass)
        for j in range(s):
            plate = p["arm.tip_plate_mass_kg"] if j + 1 == s else p["arm.constraint_plate_mass_kg"]
            self.points.append((j, np.zeros(3), self.m_end[j] - plate))
            for r in range(3):
                th = 2.0 * math.pi * r / 3.0
                self.points.append((j, np.array([a * math.cos(th), a * math.sin(th), 0.0]), plate / 3.0))
        self.loss_tau = math.inf
        if p["arm.loss_factor"] > 0.0:
            self._tune_loss_branch(p["arm.loss_factor"])

    def _spring_force(self, x: np.ndarray) -> np.ndarray:
        """The bellows' elastic law F_el(x) per segment (broadcast over (…, s, nb))."""
        sg = self.seg
        return (
            sg.k_c * x
            + (sg.k_e - sg.k_c) * ramp(x - sg.x_k, sg.w_t)
            + sg.k_lim * ramp(x - sg.x_max, sg.w_l)
            - sg.k_lim * ramp(sg.x_min - x, sg.w_l)
        )

    def _dynamic_stiffness(self) -> np.ndarray:
        sg = self.seg
        slope = (self._spring_force(np.full_like(sg.l0, 1e-7)) - self._spring_force(np.full_like(sg.l0, -1e-7))) / 2e-7
        return slope + sg.creep_k.sum(axis=-1) + 2.0 * sg.slip_k + 0.5 * sg.loss_k

    def _first_mode(self) -> float:
        """Lowest mode of the gravity-free arm at the straight rest pose (dynamic stiffness)."""
        q = self._rest_q()[None]
        m = self._mass_matrix(q, np.zeros((1, 2)), 0.0)[0]
        kd = self._dynamic_stiffness()
        k = np.zeros((self.nq, self.nq))
        for si in range(self.s):
            for i in range(self.nb):
                g = np.array([1.0, -self.ga[si, i], -self.gb[si, i]])
                k[3 * si : 3 * si + 3, 3 * si : 3 * si + 3] += kd[si, i] * np.outer(g, g)
        li = np.linalg.inv(np.linalg.cholesky(m))
        w2 = np.linalg.eigvalsh(li @ k @ li.T)
        return math.sqrt(float(w2[w2 > 1e-9].min()))

    def _tune_loss_branch(self, eta: float) -> None:
        """The Maxwell branch carrying the loss factor η at the first mode (as softpneu)."""
        for _ in range(4):
            w1 = self._first_mode()
            self.seg.loss_k = np.zeros_like(self.seg.l0)
            self.seg.loss_k = 2.0 * eta * self._dynamic_stiffness() / (1.0 - eta)
            self.loss_tau = 1.0 / w1
        self.loss_decay = math.exp(-self.h / self.loss_tau)

    def _frames(self, q: np.ndarray):
        """Section-end positions and cumulative rotations for q of shape (…, nq)."""
        pos = np.zeros(q.shape[:-1] + (3,))
        rot = np.broadcast_to(np.eye(3), q.shape[:-1] + (3, 3))
        xs, cs = [], []
        for k in range(self.s):
            r, pk = section_kin(q[..., 3 * k], q[..., 3 * k + 1], q[..., 3 * k + 2], derivatives=False)
            pos = pos + np.einsum("...ij,...j->...i", rot, pk)
            rot = rot @ r
            xs.append(pos)
            cs.append(rot)
        return xs, cs

    def _rest_q(self) -> np.ndarray:
        q = np.zeros(self.nq)
        q[0::3] = self.seg.l0.mean(axis=1)
        return q

    # ---- pose-dependent inertia (softpneu's physics/mechanics/inertia.rs) ------------------

    def _swing_dir(self, th: np.ndarray):
        sa, ca, sb, cb = np.sin(th[:, 0]), np.cos(th[:, 0]), np.sin(th[:, 1]), np.cos(th[:, 1])
        n = np.stack([sa * cb, sb, ca * cb], axis=-1)
        na = np.stack([ca * cb, np.zeros_like(sa), -sa * cb], axis=-1)
        nb = np.stack([-sa * sb, cb, -ca * sb], axis=-1)
        return n, na, nb

    def _positions(self, q: np.ndarray, th: np.ndarray, hung: bool) -> np.ndarray:
        """Positions of the lumped points and (last, when hung) the payload: (N, P, 3)."""
        xs, cs = self._frames(q)
        out = [xs[j] + np.einsum("nij,j->ni", cs[j], rho) for j, rho, _ in self.points]
        if hung:
            hook = xs[-1] + self.offset * cs[-1][:, :, 2]
            n, _, _ = self._swing_dir(th)
            out.append(hook + self.cable * math.copysign(1.0, self.g) * n)
        return np.stack(out, axis=1)

    def _chain(self, q: np.ndarray):
        kins, c = [], []
        rot = np.broadcast_to(np.eye(3), q.shape[:1] + (3, 3))
        for t in range(self.s):
            k = section_kin(q[:, 3 * t], q[:, 3 * t + 1], q[:, 3 * t + 2])
            kins.append(k)
            c.append(rot)
            rot = rot @ k[0]
        return kins, c

    def _point_jacobian(self, kins, c, end: int, rho: np.ndarray, nz: int) -> np.ndarray:
        """∂x/∂z (N, 3, nz) of a point at `rho` in section end `end`'s frame."""
        n = c[0].shape[0]
        jac = np.zeros((n, 3, nz))
        w = np.broadcast_to(rho, (n, 3))
        for t in range(end, -1, -1):
            r, pk, dp, dr = kins[t]
            jac[:, :, 3 * t] = np.einsum("nij,nj->ni", c[t], dp[:, 0])
            for j in (1, 2):
                jac[:, :, 3 * t + j] = np.einsum(
                    "nij,nj->ni", c[t], dp[:, j] + np.einsum("nij,nj->ni", dr[:, j - 1], w)
                )
            w = pk + np.einsum("nij,nj->ni", r, w)
        return jac

    def _payload_jacobian(self, kins, c, th, nz):
        jac = self._point_jacobian(kins, c, self.s - 1, np.array([0.0, 0.0, self.offset]), nz)
        _, na, nb = self._swing_dir(th)
        ell = self.cable * math.copysign(1.0, self.g)
        jac[:, :, self.nq] = ell * na
        jac[:, :, self.nq + 1] = ell * nb
        return jac

    def _mass_matrix(self, q, th, body):
        hung = body > 0.0
        nz = self.nq + (2 if hung else 0)
        kins, c = self._chain(q)
        m = np.zeros((q.shape[0], nz, nz))
        for end, rho, mass in self.points:
            jac = self._point_jacobian(kins, c, end, rho, nz)
            m += mass * np.einsum("nda,ndb->nab", jac, jac)
        if hung:
            jac = self._payload_jacobian(kins, c, th, nz)
            m += body * np.einsum("nda,ndb->nab", jac, jac)
        return m

    def hung_weight(self, t: float) -> float:
        x = min(max((t - self.load_t0) / self.attach, 0.0), 1.0) if self.attach > 0.0 else 1.0
        return self.load_from + (self.payload_kg - self.load_from) * x * x * (3.0 - 2.0 * x)

    def _accelerations(self, q, qd, th, thd, p_gauge, t):
        """M(z) z̈ = Q − Σ m J̇ ż (Kane's form, as softpneu): (q̈ (N, nq), θ̈ (N, 2))."""
        body = self.body
        hung = body > 0.0
        nq = self.nq
        nz = nq + (2 if hung else 0)
        n = q.shape[0]
        npts = len(self.points)
        # Velocity-product accelerations: second central difference along ż.
        scale = np.abs(qd).max(axis=1)
        if hung:
            scale = np.maximum(scale, np.abs(thd).max(axis=1))
        moving = scale > 0.0
        eps = np.where(moving, 1e-4 / np.where(moving, scale, 1.0), 1.0)[:, None]
        x0 = self._positions(q, th, hung)
        xp = self._positions(q + eps * qd, th + eps * thd, hung)
        xm = self._positions(q - eps * qd, th - eps * thd, hung)
        avp = np.where(moving[:, None, None], (xp - 2.0 * x0 + xm) / (eps * eps)[:, :, None], 0.0)
        rhs = np.zeros((n, nz))
        rhs[:, :nq] = self._bellows_forces(q, qd, p_gauge)
        m = np.zeros((n, nz, nz))
        kins, c = self._chain(q)
        for i, (end, rho, mass) in enumerate(self.points):
            jac = self._point_jacobian(kins, c, end, rho, nz)
            f = -mass * avp[:, i]
            f[:, 2] += mass * self.g
            rhs += np.einsum("nda,nd->na", jac, f)
            m += mass * np.einsum("nda,ndb->nab", jac, jac)
        if hung:
            jac = self._payload_jacobian(kins, c, th, nz)
            support = max(body - self.hung_weight(t), 0.0) * self.g
            f = -body * avp[:, npts]
            f[:, 2] += body * self.g - support
            rhs += np.einsum("nda,nd->na", jac, f)
            m += body * np.einsum("nda,ndb->nab", jac, jac)
            cd = 2.0 * self.swing_zeta * math.sqrt(abs(self.g) / self.cable) * body
            ja, jb = jac[:, :, nq], jac[:, :, nq + 1]
            v_rel = ja * thd[:, :1] + jb * thd[:, 1:]
            rhs[:, nq] -= cd * np.einsum("nd,nd->n", ja, v_rel)
            rhs[:, nq + 1] -= cd * np.einsum("nd,nd->n", jb, v_rel)
        zdd = np.linalg.solve(m, rhs[:, :, None])[:, :, 0]
        thdd = zdd[:, nq:] if hung else np.zeros((n, 2))
        return zdd[:, :nq], thdd

    def _advance_payload(self, t: float) -> None:
        """Payload events due by t begin a hand-over; a completed lift takes the body away."""
        while self.events_done < len(self.payload_events) and self.payload_events[self.events_done][0] <= t + 1e-12:
            te, mass = self.payload_events[self.events_done]
            self.load_from = self.hung_weight(te)
            self.load_t0 = te
            self.payload_kg = mass
            self.events_done += 1
            if mass > self.body:
                if self.body <= 0.0:
                    self.th[:] = 0.0
                    self.thd[:] = 0.0
                self.body = mass
        if self.body > self.payload_kg and t >= self.load_t0 + self.attach:
            self.body = self.payload_kg
            if self.body <= 0.0:
                self.th[:] = 0.0
                self.thd[:] = 0.0

    # ---- forces and the coupled derivative ------------------------------------------------

    def _lengths(self, q: np.ndarray) -> np.ndarray:
        """Segment lengths λ (N, s, nb)."""
        ln, u, v = q[:, 0::3], q[:, 1::3], q[:, 2::3]
        return ln[:, :, None] - self.ga * u[:, :, None] - self.gb * v[:, :, None]

    def _bellows_forces(self, q, qd, p_gauge, creep=None, slip=None, loss=None) -> np.ndarray:
        """The bellows' generalised forces Q = −Σ F ∂λ/∂q (N, nq); internal variables default
        to the state's."""
        sg = self.seg
        creep = self.creep if creep is None else creep
        slip = self.slip if slip is None else slip
        loss = self.loss if loss is None else loss
        lam = self._lengths(q)
        lamd = self._lengths(qd)
        f_el = self._spring_force(lam - sg.l0)
        dlam = lam[..., None]
        tension = (
            f_el
            + sg.damping * lamd
            + (sg.creep_k * (dlam - creep)).sum(axis=-1)
            + sg.loss_k * (lam - loss)
            + np.clip(sg.slip_k[..., None] * (dlam - slip), -sg.slip_f, sg.slip_f).sum(axis=-1)
            - p_gauge[:, None, :] * sg.area
        )
        out = np.empty_like(q)
        out[:, 0::3] = -tension.sum(axis=2)
        out[:, 1::3] = (tension * self.ga).sum(axis=2)
        out[:, 2::3] = (tension * self.gb).sum(axis=2)
        return out

    def forces(self, q, qd, p_gauge, creep, slip, loss, m_p) -> np.ndarray:
        """Static generalised forces (N, nq): the bellows plus gravity, the payload's weight at
        the hook (hanging plumb)."""
        out = self._bellows_forces(q, qd, p_gauge, creep, slip, loss)
        self._add_gravity(q, m_p, out)
        return out

    def _add_gravity(self, q, m_p, out):
        """Gravity of the section-end masses and the payload at the hook, V = −Σ m g e_z·x, differentiated
        through the chain by the backward recursion w_{t−1} = m_t p_t + R_t w_t."""
        s = self.s
        kins, c = [], []
        rot = np.broadcast_to(np.eye(3), q.shape[:1] + (3, 3))
        for t in range(s):
            k = section_kin(q[:, 3 * t], q[:, 3 * t + 1], q[:, 3 * t + 2])
            kins.append(k)
            c.append(rot)
            rot = rot @ k[0]
        m_beyond = m_p[:, None] + np.cumsum(self.m_end[::-1])[::-1][None, :]  # (N, s)
        wg = np.zeros(q.shape[:1] + (3,))
        wg[:, 2] = m_p * self.offset
        for t in range(s - 1, -1, -1):
            r, pk, dp, dr = kins[t]
            dg = self.g * c[t][:, 2, :]  # g e_zᵀ C_t
            mb = m_beyond[:, t]
            out[:, 3 * t] += mb * np.einsum("ni,ni->n", dg, dp[:, 0])
            for j in (1, 2):
                out[:, 3 * t + j] += mb * np.einsum("ni,ni->n", dg, dp[:, j]) + np.einsum(
                    "ni,nik,nk->n", dg, dr[:, j - 1], wg
                )
            wg = mb[:, None] * pk + np.einsum("nij,nj->ni", r, wg)

    def _volumes(self, q, qd):
        """Chamber volumes (variable part) and rates: Σ over sections of A λ, A λ̇ (N, nb)."""
        a = self.seg.area
        return (a * self._lengths(q)).sum(axis=1), (a * self._lengths(qd)).sum(axis=1)

    def _mass_flow(self, p_a, p_b):
        """ISO 6358 mass flow a → b (negative b → a): choked, subsonic and linearised branches."""
        fwd = p_a >= p_b
        p_up = np.where(fwd, p_a, p_b)
        p_dn = np.where(fwd, p_b, p_a)
        r = p_dn / np.where(p_up > 0.0, p_up, 1.0)
        x = (r - self.b) / (1.0 - self.b)
        phi = np.where(
            r <= self.b,
            1.0,
            np.where(
                r <= self.r_lin, np.sqrt(np.maximum(1.0 - x * x, 0.0)), self.phi_lin * (1.0 - r) / (1.0 - self.r_lin)
            ),
        )
        m = np.where(p_up > 0.0, self.flow_k * p_up * phi, 0.0)
        return np.where(fwd, m, -m)

    def _gas_deriv(self, p, vol, dvol, open_in, open_out):
        """dP/dt (Richer & Hurmuzlu 2000) and dm/dt of every chamber (N, 6)."""
        lift_in = np.clip((p - self.p_supply - self.crack) / REVERSE_LIFT_PA, 0.0, 1.0)
        lift_out = np.clip((self.p_vacuum - p - self.crack) / REVERSE_LIFT_PA, 0.0, 1.0)
        o_in = np.maximum(open_in, lift_in)
        o_out = np.maximum(open_out, lift_out)
        q_in = o_in * self._mass_flow(np.full_like(p, self.p_supply), p)
        q_out = o_out * self._mass_flow(p, np.full_like(p, self.p_vacuum))
        inflow = np.maximum(q_in, 0.0) + np.maximum(-q_out, 0.0)
        outflow = np.maximum(-q_in, 0.0) + np.maximum(q_out, 0.0)
        v = self.v_dead + vol
        dp = (self.rt * (self.k_in * inflow - self.k_out * outflow) - self.k_vol * p * dvol) / v
        return dp, q_in - q_out

    def _stage(self, p, q, qd, th, thd, open_in, open_out, t):
        vol, dvol = self._volumes(q, qd)
        dp, dm = self._gas_deriv(p, vol, dvol, open_in, open_out)
        a, ath = self._accelerations(q, qd, th, thd, p - self.p_atm, t)
        return dp, dm, a, ath

    # ---- valves, controller and sensor ----------------------------------------------------

    def _on_time(self, duty):
        on = np.clip(duty, 0.0, 1.0) * self.period
        return np.where(on < self.min_pulse, 0.0, np.where(self.period - on < self.min_pulse, self.period, on))

    def _open_time(self, t0, t1):
        """Exact time each valve passes flow during [t0, t1] (N, 12): each period j contributes
        [jT + on_delay, jT + on_j + off_delay]; overlapping or back-to-back intervals merge."""
        shape = self.on_times.shape[:2]
        if self.last_period < 0:
            return np.zeros(shape)
        n, tp = self.hist, self.period
        total = np.zeros(shape)
        cur_s, cur_e = np.zeros(shape), np.zeros(shape)
        has = np.zeros(shape, dtype=bool)
        prev_full = np.zeros(shape, dtype=bool)
        for j in range(max(self.last_period - n + 1, 0), self.last_period + 1):
            on = self.on_times[:, :, j % n]
            continues = prev_full
            prev_full = on >= tp
            start = j * tp + self.on_delay
            end = j * tp + on + self.off_delay
            valid = (on > 0.0) & (end > start)
            merge = valid & has & ((start <= cur_e) | continues)
            fresh = valid & ~merge
            total += np.where(fresh & has, np.maximum(np.minimum(cur_e, t1) - np.maximum(cur_s, t0), 0.0), 0.0)
            cur_e = np.where(merge, np.maximum(cur_e, end), np.where(fresh, end, cur_e))
            cur_s = np.where(fresh, start, cur_s)
            has = has | valid
        total += np.where(has, np.maximum(np.minimum(cur_e, t1) - np.maximum(cur_s, t0), 0.0), 0.0)
        shut = (self.last_open < 0) | ((self.last_open + 1) * tp + self.off_delay <= t0)
        return np.where(shut, 0.0, total)

    def _read_sensor(self, t):
        newest = self.next_sample - 1
        if newest < 0:
            return self.ring[:, :, 0]
        k = min(math.floor((t - self.s_delay) * self.s_rate + 1e-9), newest)
        k = max(k, newest - self.s_cap + 1, 0)
        return self.ring[:, :, k % self.s_cap]

    def _sense(self, t):
        due = math.floor(t * self.s_rate + 1e-9) + 1
        while self.next_sample < due:
            truth = self.gas_p - self.p_atm + self.s_bias
            if self.s_noise > 0.0:
                truth = truth + self.s_noise * self.rng.standard_normal(truth.shape)
            self.ring[:, :, self.next_sample % self.s_cap] = quantise(truth, self.s_quantum)
            self.next_sample += 1

    def _events(self, t0, t1):
        """Controller ticks and PWM period starts in [t0, t1), in time order."""
        while True:
            t_tick = self.ticks * self.tick
            t_pwm = self.periods * self.period
            tick_due = t_tick < t1
            pwm_due = t_pwm < t1
            if tick_due and (not pwm_due or t_tick <= t_pwm):
                e = self.p_ref - self._read_sensor(max(t_tick, t0))
                excess = np.abs(e) - self.deadzone
                d = np.where(excess > 0.0, np.minimum(self.min_duty + self.gain * excess, self.max_duty), 0.0)
                self.duty[:, 0::2] = np.where(e > 0.0, d, 0.0)
                self.duty[:, 1::2] = np.where(e > 0.0, 0.0, d)
                self.ticks += 1
            elif pwm_due:
                j = self.periods
                on = self._on_time(self.duty)
                self.on_times[:, :, j % self.hist] = on
                self.last_period = j
                self.last_open = np.where(on > 0.0, j, self.last_open)
                self.periods += 1
            else:
                return

    # ---- reset and step -------------------------------------------------------------------

    def equilibrium(self, p_gauge: np.ndarray, m_p: float) -> np.ndarray:
        """Static equilibrium of one arm (creep relaxed, slip unloaded): damped Newton on Q(q) = 0."""
        nq = self.nq

        def residual(q):
            qq = q[None]
            lam = self._lengths(qq)
            relaxed = np.repeat(lam[..., None], 2, axis=-1)
            return self.forces(qq, np.zeros_like(qq), p_gauge[None], relaxed, relaxed, lam, np.array([m_p]))[0]

        q = self._rest_q()
        for _ in range(60):
            r = residual(q)
            if np.linalg.norm(r) < 1e-10:
                break
            jac = np.empty((nq, nq))
            for k in range(nq):
                qp = q.copy()
                qp[k] += 1e-7
                jac[:, k] = (residual(qp) - r) / 1e-7
            dx = np.linalg.solve(jac, -r)
            lim = np.where(np.arange(nq) % 3 == 0, 0.02, 0.2)
            scale = min(1.0, float(np.min(lim / np.maximum(np.abs(dx), 1e-300))))
            q = q + scale * dx
        return q

    def reset(self) -> None:
        """Chambers at the initial pressure, valves shut, the arm at rest in equilibrium."""
        n, nc = self.n_envs, self.nb
        g0 = self.p["chamber.initial_pressure_kpa"] * 1e3
        p0 = self.p_atm + g0
        m0 = self.p["payload.mass_kg"]
        q = self.equilibrium(np.full(nc, g0), m0)
        self.q = np.tile(q, (n, 1))
        self.qd = np.zeros((n, self.nq))
        lam = self._lengths(self.q)
        self.creep = np.repeat(lam[..., None], 2, axis=-1)
        self.slip = self.creep.copy()
        self.loss = lam.copy()
        self.payload_kg = m0
        self.body = m0
        self.load_from = m0
        self.load_t0 = 0.0
        self.th = np.zeros((n, 2))
        self.thd = np.zeros((n, 2))
        self.events_done = 0
        vol, _ = self._volumes(self.q, self.qd)
        self.gas_p = np.full((n, nc), p0)
        self.gas_m = p0 * (self.v_dead + vol) / self.rt
        self.p_ref = np.full((n, nc), g0)
        self.duty = np.zeros((n, 2 * nc))
        self.on_times = np.zeros((n, 2 * nc, self.hist))
        self.last_open = np.full((n, 2 * nc), -1)
        self.last_period = -1
        self.periods = 0
        self.ticks = 0
        self.ring = np.full((n, nc, self.s_cap), quantise(np.array(g0 + self.s_bias), self.s_quantum))
        self.next_sample = 0
        self.substep = 0

    def step(self, setpoints_kpa: np.ndarray) -> None:
        """One control period (10 ms: 20 Heun substeps of 0.5 ms) under pressure setpoints."""
        self.p_ref = np.broadcast_to(np.asarray(setpoints_kpa, dtype=float) * 1e3, self.gas_p.shape).copy()
        h = self.h
        for _ in range(self.substeps):
            t0, t1 = self.substep * h, (self.substep + 1) * h
            self._advance_payload(t0)
            self._events(t0, t1)
            open_t = self._open_time(t0, t1) / h
            o_in, o_out = open_t[:, 0::2], open_t[:, 1::2]
            p, m, q0, qd0, th0, thd0 = self.gas_p, self.gas_m, self.q, self.qd, self.th, self.thd
            dp1, dm1, a1, b1 = self._stage(p, q0, qd0, th0, thd0, o_in, o_out, t0)
            qp, qdp, thp, thdp = q0 + h * qd0, qd0 + h * a1, th0 + h * thd0, thd0 + h * b1
            dp2, dm2, a2, b2 = self._stage(p + h * dp1, qp, qdp, thp, thdp, o_in, o_out, t1)
            self.gas_p = p + 0.5 * h * (dp1 + dp2)
            self.gas_m = m + 0.5 * h * (dm1 + dm2)
            self.q = q0 + 0.5 * h * (qd0 + qdp)
            self.qd = qd0 + 0.5 * h * (a1 + a2)
            self.th = th0 + 0.5 * h * (thd0 + thdp)
            self.thd = thd0 + 0.5 * h * (b1 + b2)
            self._update_internal(q0)
            self.substep += 1
            self._sense(t1)

    def _update_internal(self, q0):
        """Creep branches by their exact exponential update; slip anchors projected."""
        l0, l1 = self._lengths(q0)[..., None], self._lengths(self.q)[..., None]
        r = (l1 - l0) / self.h
        tau = self.creep_tau
        self.creep = l1 - r * tau + (self.creep - l0 + r * tau) * self.creep_decay
        d = self.seg.slip_f / self.seg.slip_k[..., None]
        self.slip = np.clip(self.slip, l1 - d, l1 + d)
        if self.loss_tau < math.inf:
            l0, l1, tau = l0[..., 0], l1[..., 0], self.loss_tau
            r = (l1 - l0) / self.h
            self.loss = l1 - r * tau + (self.loss - l0 + r * tau) * self.loss_decay

    def pose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground truth α, β (rad) and L (m) per env."""
        _, cs = self._frames(self.q)
        r = cs[-1]
        lateral = np.hypot(r[:, 0, 2], r[:, 1, 2])
        return np.arctan2(lateral, r[:, 2, 2]), np.arctan2(r[:, 1, 2], r[:, 0, 2]), self.q[:, 0::3].sum(axis=1)

    def pressure_kpa(self) -> np.ndarray:
        """True chamber gauge pressures, kPa (N, 6)."""
        return (self.gas_p - self.p_atm) * 1e-3


# ---------------------------------------------------------------------------------------------
# What scenarios/extensa.toml sets differently from the generic defaults among the fields the
# port reads: the on-off law and the sensor's 1 kPa quantum (docs/pneumatics.md).
RIG: dict[str, float] = {
    "controller.min_duty": 1.0,
    "controller.max_duty": 1.0,
    "pressure_sensor.quantum_kpa": 1.0,
}
# The pneumatic chain and the integrator the port has (Heun on the coupled state at the
# substep), as overrides of softpneu's extensa rig.
EARLIER_CHAIN = ["tube.model=delay", "chamber.thermal_model=polytropic", 'sim.mechanics="heun"']

# The check against softpneu on one deterministic scenario.

# Noise-free pressure sensors (the controller reads them) and no manufacturing spread, so both
# sides run exactly the same plant; a payload is hung mid-run to exercise the mass matrix update.
CHECK_OVERRIDES = {
    "pressure_sensor.noise_std_kpa": 0.0,
    "arm.spread_stiffness": 0.0,
    "arm.spread_area": 0.0,
    "arm.spread_length_m": 0.0,
}
CHECK_PAYLOAD = [(0.9, 0.5)]
# Tolerances of the check: the port evaluates the same formulas in a different order, so the
# two trajectories differ by rounding; the controller's deadzone and the PWM latching are
# thresholds that rounding could in principle flip, which would show as a kPa-sized jump.
CHECK_TOL_KPA = 1e-3
CHECK_TOL_ALPHA_DEG = 1e-4
CHECK_TOL_LENGTH_M = 1e-6


def check_setpoints(k: int) -> np.ndarray:
    """The open-loop setpoint schedule of the check (kPa gauge), one per 10 ms step k: steps
    that bend the arm, extend it under the payload, evacuate it and bend it the other way."""
    schedule = [
        (0, [150.0, 100.0, 20.0, -40.0, 20.0, 100.0]),
        (60, [190.0, 190.0, 190.0, 190.0, 190.0, 190.0]),
        (110, [-80.0, -60.0, -80.0, -60.0, -80.0, -60.0]),
        (160, [-30.0, 40.0, 120.0, 180.0, 120.0, 40.0]),
    ]
    sp = schedule[0][1]
    for start, values in schedule:
        if k >= start:
            sp = values
    return np.asarray(sp)


def run_check(steps: int = 200) -> dict[str, float]:
    """Runs softpneu and the port on the check scenario; returns the largest deviations."""
    from softpneu._softpneu import NativeEnv

    overrides = EARLIER_CHAIN + [f"{k}={v}" for k, v in CHECK_OVERRIDES.items()]
    overrides.append("payload.events=[" + ", ".join(f"{{t_s = {t}, mass_kg = {m}}}" for t, m in CHECK_PAYLOAD) + "]")
    env = NativeEnv("extensa", overrides)
    _, info = env.reset(0)
    port = ExtensaNumpy(1, params={"pressure_sensor.noise_std_kpa": 0.0}, payload_events=CHECK_PAYLOAD)
    dev = {"pressure_kpa": 0.0, "alpha_deg": 0.0, "beta_deg": 0.0, "length_m": 0.0}
    span = {"pressure_kpa": 0.0, "alpha_deg": 0.0, "length_m": 0.0}

    def compare(info):
        alpha, beta, length = port.pose()
        a_deg = math.degrees(float(alpha[0]))
        dev["pressure_kpa"] = max(
            dev["pressure_kpa"], float(np.max(np.abs(port.pressure_kpa()[0] - info["pressure_kpa"])))
        )
        dev["alpha_deg"] = max(dev["alpha_deg"], abs(a_deg - info["alpha_deg"]))
        dev["length_m"] = max(dev["length_m"], abs(float(length[0]) - info["length_m"]))
        if info["alpha_deg"] > 1.0:  # β is undefined for a straight arm
            db = (math.degrees(float(beta[0])) - info["beta_deg"] + 180.0) % 360.0 - 180.0
            dev["beta_deg"] = max(dev["beta_deg"], abs(db))
        span["pressure_kpa"] = max(span["pressure_kpa"], float(np.max(np.abs(info["pressure_kpa"]))))
        span["alpha_deg"] = max(span["alpha_deg"], info["alpha_deg"])
        span["length_m"] = max(span["length_m"], info["length_m"])

    compare(info)
    for k in range(steps):
        sp = check_setpoints(k)
        _, _, _, _, info = env.step(sp)
        port.step(sp[None])
        compare(info)
    return {**{f"max_dev_{k}": v for k, v in dev.items()}, **{f"max_{k}": v for k, v in span.items()}}


def time_port(num_envs: int, seconds: float = 2.0) -> float:
    """Env-steps/s of the port at N envs (setpoints held, after a warm-up)."""
    port = ExtensaNumpy(num_envs, params={"pressure_sensor.noise_std_kpa": 0.0})
    sp = np.tile(check_setpoints(0), (num_envs, 1))
    for _ in range(3):
        port.step(sp)
    n, t0 = 0, time.perf_counter()
    while True:
        port.step(sp)
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n * num_envs / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare a 2 s trajectory with softpneu")
    ap.add_argument("--steps", type=int, default=200, help="control steps of the check")
    ap.add_argument("--time", type=int, metavar="N", nargs="*", help="time the port at these N")
    args = ap.parse_args()
    if args.check:
        r = run_check(args.steps)
        for k, v in r.items():
            print(f"{k:24s} {v:.3e}")
        ok = (
            r["max_dev_pressure_kpa"] <= CHECK_TOL_KPA
            and r["max_dev_alpha_deg"] <= CHECK_TOL_ALPHA_DEG
            and r["max_dev_length_m"] <= CHECK_TOL_LENGTH_M
        )
        print("within tolerance" if ok else "OUTSIDE tolerance")
    for n in args.time or []:
        print(f"N = {n}: {time_port(n):,.0f} env-steps/s")


if __name__ == "__main__":
    main()
