//! Tubes between the valve manifold and a chamber: a line of lumped segments (volume, inertance,
//! Reynolds-dependent friction), or the cheap model (a pure delay plus a series conductance).

use serde::{Deserialize, Serialize};

use super::chamber::GAMMA_AIR;
use crate::consts::{RHO0_ANR, R_AIR};
use crate::lanes::{F64s, Real};

/// Most segments a line may have; fixed-size arrays keep the per-substep path allocation-free.
pub const MAX_SEGMENTS: usize = 64;

/// Reynolds number below which the flow is laminar (f = 64/Re), and above which the turbulent law
/// holds alone; between, the two friction laws are blended smoothly (Moody's transition region).
pub const RE_LAMINAR: f64 = 2300.0;
/// Reynolds number at which the turbulent friction law takes over completely.
pub const RE_TURBULENT: f64 = 4000.0;

/// Prandtl number of air near 20 °C (0.709 at 300 K, Incropera & DeWitt, *Fundamentals of Heat
/// and Mass Transfer*, Table A.4).
pub const PRANDTL_AIR: f64 = 0.71;

/// Shear modes of the frequency-dependent friction: (n_k, m_k) with
/// ζ(x) ≈ 8 + x + Σ m_k x/(x + n_k), x = s r0²/ν ([`super::line_theory::shear_ratio`]). The first
/// is the bore's slowest shear mode exactly (n = j_{2,1}², m = 4: Zielke's weighting function's
/// first term); the rest lump the remaining modes at n_1·4^k, their weights fitted (non-negative
/// least squares on the relative error over x ≤ 10⁴, Σ m/n = 1/3 held so that the low-frequency
/// inertance is the parabolic profile's 4/3) to within 0.7 % of ζ (test
/// `the_modes_are_the_theory_to_a_fraction_of_a_percent`). The poles' ratio of 4 makes each
/// mode's decay over a step the previous one's to the fourth power: one exponential per line.
pub const FRICTION_MODES: [(f64, f64); 5] = [
    (26.374_616_427_163_392, 4.0),
    (26.374_616_427_163_392 * 4.0, 10.740_200_713_192_422),
    (26.374_616_427_163_392 * 16.0, 15.647_464_828_667_916),
    (26.374_616_427_163_392 * 64.0, 28.802_857_466_233_668),
    (26.374_616_427_163_392 * 256.0, 173.690_222_210_551_3),
];

/// Heat-conduction modes of the nodes' exchange with the wall: (r_k, c_k) of the gas's
/// temperature response to its density, T̂/T = g(x) ρ̂/ρ with
/// g(x) = 1/(1 − (γ − 1)/γ φ(x)) − 1 ≈ Σ c_k x/(x + r_k), x = s r0²/α (φ of
/// [`super::line_theory::thermal_ratio`]): 0 at low frequency (isothermal), γ − 1 at high
/// (adiabatic, T ∝ ρ^{γ−1}). Poles at r_1·4^k, r_1 and the weights fitted as the
/// shear modes' are (Σ c = γ − 1 and Σ c/r = (γ − 1)/(8γ), the theory's limits, held), the gas's
/// compliance 1/(1 + g) within 0.6 % of the theory's 1 − (γ − 1)/γ φ. Density rather than pressure
/// drives them because a node's density after a step is known exactly from its mass, so a large
/// compression heats it without an implicit solve.
pub const THERMAL_MODES: [(f64, f64); 6] = [
    (2.042_108_763_718_453, 0.006_715_356_284_377_034_5),
    (2.042_108_763_718_453 * 4.0, 0.249_265_868_347_154_45),
    (2.042_108_763_718_453 * 16.0, 0.045_649_845_716_407_76),
    (2.042_108_763_718_453 * 64.0, 0.063_948_301_092_983_62),
    (2.042_108_763_718_453 * 256.0, 0.005_021_594_676_867_972),
    (2.042_108_763_718_453 * 1024.0, 0.029_399_033_796_364_767),
];

/// Shear modes per element.
pub const NF: usize = FRICTION_MODES.len();
/// Conduction modes per node.
pub const NT: usize = THERMAL_MODES.len();

crate::param_enum! {
    /// How a tube is modelled.
    pub enum TubeModel {
        /// N lumped segments (volume, inertance, friction from the Reynolds number): delay,
        /// attenuation, wave reflections and the pressure gradient along the line emerge.
        Segmented = "segmented",
        /// A pure transport delay L/c on the valve's action plus the line's volume added to the
        /// chamber and its resistance folded into the valve as a series ISO 6358 conductance
        /// (fixed friction factor). Leaves out: the pressure difference along the line (the
        /// manifold reads the chamber), wave dynamics, the line's own storage between valve and
        /// chamber, and the Reynolds dependence of friction.
        Delay = "delay",
    }
}

crate::param_enum! {
    /// What the segmented line's elements and nodes lose besides their inertance and compliance.
    pub enum LineLosses {
        /// The dissipative line of the small-signal theory (`line_theory`): frequency-dependent
        /// wall shear (the bore's shear modes) and heat exchange with the wall (its conduction
        /// modes, from isothermal at low frequency to adiabatic at high), Crank–Nicolson in time;
        /// the steady (Reynolds-dependent) friction law follows the flow's developed part, so an
        /// oscillating flow's boundary layer stays laminar. Node 0 holds half a segment and the
        /// chamber the other half (a line's ends carry half a cell each).
        FrequencyDependent = "frequency_dependent",
        /// The zero-frequency limits: quasi-steady friction of the instantaneous flow's Reynolds
        /// number and isothermal nodes (waves at √(R T)). Cheaper; accurate below about half the
        /// line's first resonance, with resonances several times too sharp above.
        QuasiSteady = "quasi_steady",
    }
}

crate::param_table! {
    /// The tube from the valve manifold to each chamber (one per chamber, shared by its inlet and outlet valves).
    pub struct TubeParams {
        /// Line model: `segmented` (a line of lumped segments; the ExtenSA rig's) or `delay` (pure delay + series conductance, the cheaper generic default; see docs/pneumatics.md for what it leaves out).
        model: TubeModel = TubeModel::Delay;
        /// Losses of the segmented line: `frequency_dependent` (the line of line theory: within 10 % in gain and 10° in phase of it up to the third resonance, docs/pneumatics.md) or `quasi_steady` (the zero-frequency limits: steady friction, isothermal nodes; cheaper).
        losses: LineLosses = LineLosses::QuasiSteady;
        /// Number of lumped segments of the segmented line (convergence study in docs/pneumatics.md: quasi-steady, 16 is within 0.5 % of 32; frequency-dependent, 32 within 0.5 % of 64, 16 within 1.1 %).
        segments: usize = 16, range = [1, 64];
        /// Tube length. 0 removes the tube (no delay, resistance or volume).
        length_m: f64 = 2.0, range = [0.0, 50.0], unit = "m";
        /// Inner diameter.
        inner_diameter_mm: f64 = 4.0, range = [0.5, 50.0], unit = "mm";
        /// Darcy friction factor of the delay model only (Blasius at Re ≈ 10⁴: 0.032); the segmented line takes it from the Reynolds number.
        friction_factor: f64 = 0.032, range = [0.005, 0.2];
        /// Speed of sound of the delay model only (its delay is length / speed; 343 m/s is √(γ R T) at 20 °C, the speed of a step's front on the frequency-dependent line); in the segmented line the wave speed emerges (quasi-steady: √(R T) ≈ 290 m/s; frequency-dependent: from √(R T) at low frequency towards √(γ R T) at high).
        speed_of_sound_m_s: f64 = 343.0, range = [100.0, 1000.0], unit = "m/s";
        /// Internal volume of the valve block between the valves and the tube (the valves' outlet ports, the block's bores, the fitting). In the segmented line it is node 0's, beside the first segment's, so a pressure sensor at the manifold reads a volume that does not shrink with `segments` (with 0 it does, and such a sensor is refused); in the delay model it adds to the chamber's.
        manifold_volume_ml: f64 = 0.0, range = [0.0, 1000.0], unit = "mL";
    }
}

/// Derived tube properties of the delay model in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tube {
    /// Transport delay L / c, s.
    pub delay_s: f64,
    /// Internal volume π D²/4 · L, m³ (added to the chamber's dead volume).
    pub volume_m3: f64,
    /// Equivalent ISO 6358 sonic conductance, m³/(s·Pa) (∞ for no tube).
    pub conductance_m3_s_pa: f64,
}

impl Tube {
    /// Derives delay, volume and equivalent conductance. `b` is the critical ratio of the valve
    /// the tube is in series with, `t_k` the gas temperature.
    ///
    /// Equivalent conductance: Darcy–Weisbach Δp = f (L/D) ρ v²/2 gives
    /// ṁ = A √(2 ρ Δp D / (f L)) with ρ = p_up/(R T); the ISO 6358 subsonic law near r → 1 is
    /// ṁ ≈ C ρ0 √(2 p_up Δp / (1 − b)). Equating the two: C = A √((1 − b) D / (R T f L)) / ρ0.
    pub fn new(p: &TubeParams, b: f64, t_k: f64) -> Self {
        let d = p.inner_diameter_mm * 1e-3;
        let area = std::f64::consts::PI * d * d / 4.0;
        if p.length_m <= 0.0 {
            return Self { delay_s: 0.0, volume_m3: 0.0, conductance_m3_s_pa: f64::INFINITY };
        }
        let c = area * ((1.0 - b) * d / (R_AIR * t_k * p.friction_factor * p.length_m)).sqrt() / RHO0_ANR;
        Self { delay_s: p.length_m / p.speed_of_sound_m_s, volume_m3: area * p.length_m, conductance_m3_s_pa: c }
    }
}

/// Dynamic viscosity of air by Sutherland's law, μ = μ0 (T/T0)^{3/2} (T0 + S)/(T + S) with
/// μ0 = 1.716e-5 Pa·s at T0 = 273.15 K and S = 110.4 K (White, Viscous Fluid Flow, Table 1-2):
/// 1.81e-5 Pa·s at 20 °C.
pub fn air_viscosity_pa_s(t_k: f64) -> f64 {
    let (mu0, t0, s) = (1.716e-5, 273.15, 110.4);
    mu0 * (t_k / t0).powf(1.5) * (t0 + s) / (t_k + s)
}

/// ln 6.9, for Haaland's smooth-wall law.
const LN_6_9: f64 = 1.931_521_411_603_213_8;
/// 1.8 / ln 10: Haaland's 1/√f = −1.8 log10(6.9/Re) = (ln Re − ln 6.9) · 1.8/ln 10.
const HAALAND_PER_LN: f64 = 0.781_730_067_425_853_3;

/// The natural logarithm of a finite, normal `x` ≥ 1, branch-free and without a libm call, so
/// that the friction law vectorises with the rest of the line. x = 2^e · m with m ∈ [√½, √2):
/// ln x = e ln 2 + 2 atanh(s), s = (m − 1)/(m + 1), |s| ≤ 0.1716, and atanh(s)/s =
/// Σ s^{2k}/(2k + 1) summed to k = 10, whose next term is below 2·10⁻¹⁷ of the sum (Abramowitz
/// & Stegun 4.1.28). Within a few ulp of libm (`ln_matches_libm_to_a_few_ulp`).
#[inline(always)]
fn ln_ge1<R: Real>(x: R) -> R {
    let (e1, m1) = x.biased_exponent_and_mantissa();
    let big = m1.gt(R::splat(std::f64::consts::SQRT_2));
    let m = R::select(big, R::splat(0.5) * m1, m1);
    let e = R::select(big, e1 - R::splat(1022.0), e1 - R::splat(1023.0));
    let s = (m - R::splat(1.0)) / (m + R::splat(1.0));
    let z = s * s;
    let mut p = R::splat(1.0 / 21.0);
    for c in [1.0 / 19.0, 1.0 / 17.0, 1.0 / 15.0, 1.0 / 13.0, 1.0 / 11.0, 1.0 / 9.0, 1.0 / 7.0, 1.0 / 5.0, 1.0 / 3.0, 1.0] {
        p = p.mul_add(z, R::splat(c));
    }
    e.mul_add(R::splat(std::f64::consts::LN_2), R::splat(2.0) * s * p)
}

/// The Darcy friction factor of a hydraulically smooth tube as a fraction, f·Re = N / D²: 64
/// (Hagen–Poiseuille) below Re = 2300, as (64, 1); Haaland's explicit fit of Colebrook for a
/// smooth wall, 1/√f = D = −1.8 log10(6.9/Re), for Re ≥ 4000; a C¹ smoothstep blend w of the two
/// in between, f·Re = (1 − w) 64 + w Re/D², so N = (1 − w) 64 D² + w Re. The laminar lanes are
/// a select, and a pack whose lanes are all laminar (most of the line, most of the time) skips
/// the logarithm: a lane gets the same bits whichever its pack. D is taken at max(Re, 2300),
/// where it is finite and positive. Returned as a fraction so that the line's update folds the
/// division into its own.
#[inline(always)]
fn friction_fraction<R: Real>(re: R) -> (R, R) {
    let laminar = R::splat(RE_LAMINAR).gt(re);
    if R::all(laminar) {
        return (R::splat(64.0), R::splat(1.0));
    }
    let d = (ln_ge1(re.max(R::splat(RE_LAMINAR))) - R::splat(LN_6_9)) * R::splat(HAALAND_PER_LN);
    let d2 = d * d;
    let s = ((re - R::splat(RE_LAMINAR)) * R::splat(1.0 / (RE_TURBULENT - RE_LAMINAR))).max(R::splat(0.0)).min(R::splat(1.0));
    let w = s * s * (R::splat(3.0) - R::splat(2.0) * s);
    let num = ((R::splat(1.0) - w) * R::splat(64.0)).mul_add(d2, w * re);
    (R::select(laminar, R::splat(64.0), num), R::select(laminar, R::splat(1.0), d2))
}

/// f·Re of the Darcy friction factor for a hydraulically smooth tube (`friction_fraction`):
/// 64 for Re ≤ 2300, Haaland's smooth-wall law for Re ≥ 4000, a C¹ smoothstep blend between.
/// Returned as f·Re so that the laminar limit Re → 0 stays finite.
#[inline]
pub fn friction_f_re(re: f64) -> f64 {
    let (num, d2) = friction_fraction(re);
    num / d2
}

/// The segmented line in SI units: N nodes (segment volumes) joined by N elements (inertance
/// dx/A and wall friction); node 0 is at the valve manifold, element N − 1 ends in the chamber.
/// With [`LineLosses::FrequencyDependent`] each element carries [`NF`] shear modes and each node
/// [`NT`] conduction modes; with [`LineLosses::QuasiSteady`] the nodes are isothermal and the
/// friction is the steady law's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Line {
    /// Number of segments.
    pub n: usize,
    /// Segment length, m.
    pub dx_m: f64,
    /// Bore area, m².
    pub area_m2: f64,
    /// Inner diameter, m.
    pub d_m: f64,
    /// Volume of one segment, m³.
    pub v_seg_m3: f64,
    /// The valve block's volume at node 0, besides its segment's, m³.
    pub manifold_m3: f64,
    /// R·T of the line gas at the wall temperature, J/kg.
    pub rt: f64,
    /// Dynamic viscosity, Pa·s.
    pub mu_pa_s: f64,
    /// The speed the line's stability limit is set by: the isothermal √(R T) of the quasi-steady
    /// line, the adiabatic √(γ R T) (the fronts of the frequency-dependent one), m/s.
    pub wave_speed_m_s: f64,
    /// The line's losses.
    pub losses: LineLosses,
    /// Wall temperature, K.
    pub t_wall_k: f64,
}

/// The state of one line: node pressures and element mass flows, one of each per segment, and
/// with frequency-dependent losses the modes' states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LineState {
    /// Node absolute pressures, Pa (node 0 at the manifold).
    pub p: Box<[f64]>,
    /// Mass flow of element j from node j to node j + 1 (the last into the chamber), kg/s.
    pub q: Box<[f64]>,
    /// Shear modes' excess flows y = q − z_k (the flow less its part that has relaxed into
    /// mode k's profile), kg/s, `[element][mode]` ([`NF`] per element; empty when quasi-steady).
    #[serde(default)]
    pub y: Box<[f64]>,
    /// Conduction modes' gas temperature excesses over the wall, K, `[node][mode]` ([`NT`] per
    /// node; the node's temperature is the wall's plus their sum; empty when quasi-steady).
    #[serde(default)]
    pub th: Box<[f64]>,
}

impl LineState {
    /// A quasi-steady line of `n` segments at rest at pressure `p` (a frequency-dependent line's
    /// state, with its modes, is [`Line::at_rest`]).
    pub fn at_rest(n: usize, p: f64) -> Self {
        Self { p: vec![p; n].into_boxed_slice(), q: vec![0.0; n].into_boxed_slice(), y: Box::new([]), th: Box::new([]) }
    }

    /// Bytes this state owns on the heap.
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.p)
            + std::mem::size_of_val(&*self.q)
            + std::mem::size_of_val(&*self.y)
            + std::mem::size_of_val(&*self.th)
    }
}

/// What a line's modes do over one step of its substep, for the line's mean density (one set
/// per line per substep, lane by lane): each shear mode's decay e_k = e^{−n_k ν dt/r0²} and
/// w_k = (1 − e_k)/(n_k ν dt/r0²) (the mean of e^{−rt} over the step), with the weighted sums
/// the element update takes; each conduction mode's decay and its share of a pressure step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ModeFactors<R> {
    e: [R; NF],
    w: [R; NF],
    mw: [R; NF],
    /// Σ m_k (1 − w_k)/(n_k ν dt/r0²).
    c1: R,
    et: [R; NT],
    /// c_k w_k of the conduction modes: each one's share of a step's (log) density change.
    cw: [R; NT],
    /// Σ c_k w_k.
    c_w: R,
}

/// (e⁴, 1 − e⁴) from (e, 1 − e), without cancellation: 1 − e⁴ = (1 − e)(1 + e)(1 + e²).
#[inline(always)]
fn pow4<R: Real>(e: R, one_minus: R) -> (R, R) {
    let e2 = e * e;
    (e2 * e2, one_minus * (e + 1.0) * (e2 + 1.0))
}

impl Line {
    /// The line of a tube with `segments` segments at gas temperature `t_k`.
    pub fn new(p: &TubeParams, t_k: f64) -> Self {
        let n = p.segments.clamp(1, MAX_SEGMENTS);
        let d = p.inner_diameter_mm * 1e-3;
        let area = std::f64::consts::PI * d * d / 4.0;
        let dx = p.length_m / n as f64;
        let rt = R_AIR * t_k;
        let speed = if p.losses == LineLosses::FrequencyDependent { (GAMMA_AIR * rt).sqrt() } else { rt.sqrt() };
        Self {
            n,
            dx_m: dx,
            area_m2: area,
            d_m: d,
            v_seg_m3: area * dx,
            manifold_m3: p.manifold_volume_ml * 1e-6,
            rt,
            mu_pa_s: air_viscosity_pa_s(t_k),
            wave_speed_m_s: speed,
            losses: p.losses,
            t_wall_k: t_k,
        }
    }

    /// Whether the line carries modes (frequency-dependent losses).
    #[inline(always)]
    pub fn has_modes(&self) -> bool {
        self.losses == LineLosses::FrequencyDependent
    }

    /// Node 0's volume: its segment's (half of it with frequency-dependent losses, the line's
    /// first half-cell) and the valve block's, m³.
    #[inline(always)]
    pub fn node0_volume_m3(&self) -> f64 {
        if self.has_modes() {
            0.5 * self.v_seg_m3 + self.manifold_m3
        } else {
            self.v_seg_m3 + self.manifold_m3
        }
    }

    /// The line's last half-cell, which the chamber's gas holds (frequency-dependent losses;
    /// 0 otherwise), m³.
    pub fn end_volume_m3(&self) -> f64 {
        if self.has_modes() {
            0.5 * self.v_seg_m3
        } else {
            0.0
        }
    }

    /// Internal volume its nodes hold (the segments', less the chamber's half-cell, and the
    /// valve block's), m³.
    pub fn volume_m3(&self) -> f64 {
        self.v_seg_m3 * self.n as f64 + self.manifold_m3 - self.end_volume_m3()
    }

    /// A line at rest at pressure `p`, at the wall temperature.
    pub fn at_rest(&self, p: f64) -> LineState {
        let mut s = LineState::at_rest(self.n, p);
        if self.has_modes() {
            s.y = vec![0.0; self.n * NF].into_boxed_slice();
            s.th = vec![0.0; self.n * NT].into_boxed_slice();
        }
        s
    }

    /// Whether `s` has this line's shape.
    pub fn fits(&self, s: &LineState) -> bool {
        let (ny, nt) = if self.has_modes() { (self.n * NF, self.n * NT) } else { (0, 0) };
        s.p.len() == self.n && s.q.len() == self.n && s.y.len() == ny && s.th.len() == nt
    }

    /// Largest time step of the explicit (symplectic Euler) wave update. c·dt/dx ≤ 1 is the
    /// staggered scheme's stability limit. The quasi-steady line runs at 0.4 of it for accuracy
    /// (its implicit friction is first order in dt, so the line's step is kept independent of the
    /// plant's substep: at the default 16 segments a 0.5 ms substep and a 0.25 ms one both give
    /// the line 0.17 ms steps); the frequency-dependent one, second order in time (Crank–Nicolson
    /// friction, the modes integrated exactly), at 0.8 of it for its fastest (adiabatic) waves
    /// (the staggered scheme's dispersion in space and in time cancel as it nears 1).
    pub fn max_dt_s(&self) -> f64 {
        let courant = if self.has_modes() { 0.8 } else { 0.4 };
        courant * self.dx_m / self.wave_speed_m_s
    }

    /// The Reynolds number of a mass flow q: Re = |q| D / (A μ).
    #[inline]
    pub fn reynolds(&self, q: f64) -> f64 {
        q.abs() * self.d_m / (self.area_m2 * self.mu_pa_s)
    }

    /// The friction rate g (1/s) of an element carrying q at mean pressure p: dq/dt = (A/dx) Δp − g q,
    /// g = f |q| / (2 D ρ A) = (f·Re) μ / (2 D² ρ) (Darcy–Weisbach; laminar: 32 μ/(ρ D²)).
    #[inline]
    pub fn friction_rate(&self, q: f64, p_mean: f64) -> f64 {
        let rho = p_mean.max(1.0) / self.rt;
        friction_f_re(self.reynolds(q)) * self.mu_pa_s / (2.0 * self.d_m * self.d_m * rho)
    }

    /// Air held by the line's nodes, kg (with frequency-dependent losses each node at the wall
    /// temperature plus its modes' excesses).
    pub fn mass_kg(&self, s: &LineState) -> f64 {
        if !self.has_modes() {
            return s.p[..self.n].iter().sum::<f64>() * self.v_seg_m3 / self.rt + s.p[0] * self.manifold_m3 / self.rt;
        }
        (0..self.n)
            .map(|j| {
                // Summed from the wall's temperature up, in the order the step sums it.
                let t = s.th[j * NT..(j + 1) * NT].iter().fold(self.t_wall_k, |t, x| t + x);
                let v = if j == 0 { self.node0_volume_m3() } else { self.v_seg_m3 };
                s.p[j] * v / (R_AIR * t)
            })
            .sum()
    }

    /// Advances a line by `dt` (symplectic Euler: element flows first, from the node pressures,
    /// with the friction implicit; then the node pressures from the new flows). Node 0 receives
    /// `q0 + s0 δ` from its valves (kg/s, linearised in its own pressure change δ, `s0` ≤ 0) and
    /// is updated implicitly in that term, so the valve's stiffness on a small segment volume
    /// does not limit the step; the last element discharges into a chamber at pressure `p_ch`.
    /// Returns (δ of node 0, flow into the chamber over the step).
    ///
    /// The element update is q' = (q + dt (A/dx) Δp) / (1 + dt g) with g of
    /// [`Line::friction_rate`] written over one denominator, g = (f·Re) μ R T / (2 D² p̄), and
    /// f·Re = N / D_H² of `friction_fraction` (D_H Haaland's 1/√f):
    /// q' = (q + dt (A/dx) Δp) · 2D² p̄ D_H² / (2D² p̄ D_H² + dt μ R T N), one division per element
    /// besides the logarithm's. Branch-free, so the element loop compiles to packed SIMD; the
    /// products are fused (`mul_add`, exactly rounded), so every vector width and every CPU give
    /// the same bits. The caller picks the instruction set once for all its lines
    /// (`Line::advance_body` inlined into a `target_feature` function); this entry point
    /// compiles for the baseline.
    ///
    /// A line with frequency-dependent losses takes its modes' factors at its mean pressure at
    /// the step's start (the plant takes them once per substep).
    #[inline]
    pub fn advance(&self, s: &mut LineState, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64) {
        if self.has_modes() {
            assert!(self.fits(s), "a state of this line's shape (Line::at_rest), with its modes' states");
            if dt <= 0.0 {
                return (0.0, s.q[self.n - 1]);
            }
            let f = self.mode_factors(self.mean_pressure(&s.p), dt);
            let LineState { p, q, y, th } = s;
            return self.advance_modes(p, q, y, th, &f, q0, s0, p_ch, dt);
        }
        self.advance_body(s, q0, s0, p_ch, dt)
    }

    crate::isa_dispatch! {
        /// [`Line::advance`] on the widest instruction set this CPU has ([`crate::isa::detected`]),
        /// as the plant's substep runs it (the same bits as [`Line::advance`]).
        pub fn advance_detected / advance_avx2 / advance_avx512 = advance_body(&self, s: &mut LineState, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64)
    }

    /// [`Line::advance`], always inlined, for callers compiled with a wider instruction set.
    #[inline(always)]
    pub(crate) fn advance_body(&self, s: &mut LineState, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64) {
        let n = self.n;
        let (k, gain, brake, c, c0) = self.step_consts(dt);
        let (gain, brake) = (F64s::<LANES>::splat(gain), F64s::<LANES>::splat(brake));
        // Packs of LANES elements. Whole packs of the interior read the node array at an offset
        // of one (no copy of it, which would cost a store-forwarding stall per vector load); the
        // last pack gathers its lanes, the last element's downstream node being the chamber,
        // and pads past the line with the chamber's pressure and no flow (lanes it then drops).
        // A lane computes what the scalar does, so the packing changes no bit.
        let mut j = 0;
        while j + LANES < n {
            let q = F64s::<LANES>::load(&s.q[j..]);
            let (pa, pb) = (F64s::<LANES>::load(&s.p[j..]), F64s::<LANES>::load(&s.p[j + 1..]));
            k.flow(q, pa, pb, gain, brake).store(&mut s.q[j..]);
            j += LANES;
        }
        let at = |x: &[f64], i: usize, past: f64| if i < n { x[i] } else { past };
        let q = F64s::<LANES>(std::array::from_fn(|l| at(&s.q, j + l, 0.0)));
        let pa = F64s::<LANES>(std::array::from_fn(|l| at(&s.p, j + l, p_ch)));
        let pb = F64s::<LANES>(std::array::from_fn(|l| at(&s.p, j + l + 1, p_ch)));
        let last = k.flow(q, pa, pb, gain, brake);
        s.q[j..n].copy_from_slice(&last.0[..n - j]);
        let delta = manifold(c0, q0, s0, s.q[0]);
        s.p[0] += delta;
        for j in 1..n {
            s.p[j] = node(c, s.q[j - 1], s.q[j], s.p[j]);
        }
        (delta, s.q[n - 1])
    }

    /// [`Line::advance`] of a pack of lines of equal geometry, one per lane (a plant each):
    /// `p` and `q` hold the nodes and elements, each a pack. Element by element, so each lane
    /// computes what [`Line::advance`] computes for its plant, bit for bit.
    #[inline(always)]
    pub(crate) fn advance_lanes<R: Real>(&self, p: &mut [R], q: &mut [R], q0: R, s0: R, p_ch: R, dt: R) -> (R, R) {
        let n = self.n;
        let (k, gain, brake, c, c0) = self.step_consts(dt);
        for j in 0..n {
            let pb = if j + 1 < n { p[j + 1] } else { p_ch };
            q[j] = k.flow(q[j], p[j], pb, gain, brake);
        }
        let delta = manifold(c0, q0, s0, q[0]);
        p[0] = p[0] + delta;
        for j in 1..n {
            p[j] = node(c, q[j - 1], q[j], p[j]);
        }
        (delta, q[n - 1])
    }

    /// The modes' factors for one substep's steps of `dt` at the line's mean pressure `p_mean`
    /// (absolute, Pa), lane by lane: one `exp_m1` for the shear modes and one for the conduction
    /// modes, the rest by the poles' ratios of 4 ([`pow4`]).
    #[inline(always)]
    pub(crate) fn mode_factors<R: Real>(&self, p_mean: R, dt: R) -> ModeFactors<R> {
        let r0_sq = 0.25 * self.d_m * self.d_m;
        // u = ν dt/r0² with ν = μ R T/p̄; its inverse, once.
        let brake = dt * R::splat(self.mu_pa_s * self.rt);
        let inv_u = p_mean.max(R::splat(1.0)) * r0_sq / brake;
        let u = brake / (p_mean.max(R::splat(1.0)) * r0_sq);
        let one = R::splat(1.0);
        let mut e = [one; NF];
        let mut he = [R::zero(); NF];
        he[0] = -(-(u * FRICTION_MODES[0].0)).exp_m1();
        e[0] = one - he[0];
        for k in 1..NF {
            (e[k], he[k]) = pow4(e[k - 1], he[k - 1]);
        }
        let (mut w, mut mw, mut c1) = ([R::zero(); NF], [R::zero(); NF], R::zero());
        for k in 0..NF {
            let (n, m) = FRICTION_MODES[k];
            w[k] = he[k] * inv_u * (1.0 / n);
            mw[k] = w[k] * m;
            c1 = c1 + (one - w[k]) * inv_u * (m / n);
        }
        let inv_ut = inv_u * PRANDTL_AIR;
        let mut et = [one; NT];
        let mut het = [R::zero(); NT];
        het[0] = -(-(u * (THERMAL_MODES[0].0 / PRANDTL_AIR))).exp_m1();
        et[0] = one - het[0];
        for k in 1..NT {
            (et[k], het[k]) = pow4(et[k - 1], het[k - 1]);
        }
        let (mut cw, mut c_w) = ([R::zero(); NT], R::zero());
        for k in 0..NT {
            let (r, c) = THERMAL_MODES[k];
            cw[k] = het[k] * inv_ut * (c / r);
            c_w = c_w + cw[k];
        }
        ModeFactors { e, w, mw, c1, et, cw, c_w }
    }

    /// The mean of a line's node pressures (what its modes' rates are taken at), Pa.
    #[inline(always)]
    pub(crate) fn mean_pressure<R: Real>(&self, p: &[R]) -> R {
        let mut s = R::zero();
        for &x in &p[..self.n] {
            s = s + x;
        }
        s * (1.0 / self.n as f64)
    }

    /// One step of `dt` of a line with frequency-dependent losses, element by element (one
    /// plant's, or a pack's lane by lane: the same bits either way), with the modes' factors `f`
    /// of its substep; as [`Line::advance`] otherwise.
    ///
    /// Element (mass flow q from node pressure p_a to p_b, the wall shear of the steady law at
    /// the developed flow's Reynolds number plus the shear modes, Crank–Nicolson in the
    /// steady friction, or the θ-method with θ = 1 − 1/λ where its rate λ = 8 f c exceeds 2,
    /// and exact in the modes for a flow changing linearly over the step):
    /// q' (1 + c(4 f + C1)) = q (1 − c(4 f − C1)) + dt (A/dx)(p_a − p_b) − c Σ m_k w_k y_k,
    /// y_k' = e_k y_k + w_k (q' − q), c = ν dt/r0² (the element's own density), f = (f·Re)/64
    /// of the developed flow z_1 = q − y_1 (the slowest mode's relaxed part).
    ///
    /// Node (its gas temperature T = T_w + Σ θ_k, each mode heated by compression and relaxing
    /// to the wall, dθ_k/dt = c_k T d(ln ρ)/dt − r_k θ_k, exact for a density changing
    /// exponentially over the step): its mass after the step m' = m + dt (q_in − q_out) exactly,
    /// θ_k' = e_k θ_k + c_k w_k T ln(ρ'/ρ), p' = m' R T'/V with T' = T_w + Σ θ_k'; node 0 implicit
    /// in its valves' linearised flow as in [`Line::advance`].
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn advance_modes<R: Real>(
        &self,
        p: &mut [R],
        q: &mut [R],
        y: &mut [R],
        th: &mut [R],
        f: &ModeFactors<R>,
        q0: R,
        s0: R,
        p_ch: R,
        dt: R,
    ) -> (R, R) {
        let n = self.n;
        let r0_sq = 0.25 * self.d_m * self.d_m;
        let re_per_q = self.d_m / (self.area_m2 * self.mu_pa_s);
        let gain = dt * R::splat(self.area_m2 / self.dx_m);
        let brake = dt * R::splat(self.mu_pa_s * self.rt);
        let choke = self.area_m2 * (GAMMA_AIR / self.rt).sqrt();
        // Half a node's air per unit pressure, per step: V/(2 R T dt).
        let hold = R::splat(0.5 * self.v_seg_m3 / self.rt) / dt;
        let hold_0 = R::splat(0.5 * self.node0_volume_m3() / self.rt) / dt;
        for j in 0..n {
            let pb = if j + 1 < n { p[j + 1] } else { p_ch };
            let ys = &mut y[j * NF..(j + 1) * NF];
            let q_old = q[j];
            let (num, d2) = friction_fraction((q_old - ys[0]).abs() * R::splat(re_per_q));
            let pr = (R::splat(0.5) * (p[j] + pb)).max(R::splat(1.0)) * r0_sq;
            let mut sum_y = R::zero();
            for k in 0..NF {
                sum_y = f.mw[k].mul_add(ys[k], sum_y);
            }
            // The steady friction's rate over the step, λ = 8 f ν dt/r0², times P d2: B. Its
            // explicit share is Crank–Nicolson's half while λ ≤ 2 and at most 1 beyond (the
            // θ-method with θ = max(½, 1 − 1/λ)), so a stiff friction decays without the
            // trapezoid's sign flips.
            let a = pr * d2;
            let b_all = brake * num * 0.125;
            let b_ex = (R::splat(0.5) * b_all).min(a);
            let b_im = b_all - b_ex;
            let c = brake * f.c1 * d2;
            let rhs = q_old * (a - b_ex + c) + d2 * (pr * gain * (p[j] - pb) - brake * sum_y);
            // No element carries more than its upstream gas at the speed of sound, nor more than
            // half of its upstream node's air in one step: the line has no convective term, so
            // nothing else stops a flow past Mach 1 where a real tube chokes, and the nodes are
            // explicit in it (at this step's Courant number a node would otherwise empty within a
            // step at Mach ≈ 0.6, beyond which the line's physics does not hold anyway).
            let forward = (p[j] * choke).min(p[j] * if j == 0 { hold_0 } else { hold });
            let backward = if j + 1 < n { (pb * choke).min(pb * hold) } else { pb * choke };
            let q_new = (rhs / (a + b_im + c)).max(-backward).min(forward);
            let dq = q_new - q_old;
            for k in 0..NF {
                ys[k] = f.e[k].mul_add(ys[k], f.w[k] * dq);
            }
            q[j] = q_new;
        }
        // Per node, in σ = p/T = R ρ: its air after the step, σ' = σ + dt R/V (q_in − q_out),
        // exactly; each mode heated by the step's log density change, ln(σ'/σ) ≈ 2(σ' − σ)/(σ' + σ),
        // θ_k' = e_k θ_k + c_k w_k T ln(σ'/σ); and p' = σ' T' with T' = T_w + Σ θ_k'.
        let c_seg = dt * R::splat(R_AIR / self.v_seg_m3);
        let c_0 = dt * R::splat(R_AIR / self.node0_volume_m3());
        let tw = R::splat(self.t_wall_k);
        let mut delta = R::zero();
        for j in 0..n {
            let ts = &mut th[j * NT..(j + 1) * NT];
            let (mut t, mut t_e) = (tw, tw);
            for k in 0..NT {
                t = t + ts[k];
                t_e = f.et[k].mul_add(ts[k], t_e);
            }
            let pj = p[j];
            let sigma = pj / t;
            let heat = f.c_w * t;
            let s_new = if j == 0 {
                // Node 0's valves deliver q0 + s0 δ: δ from the balance linearised in σ', then
                // the air they booked.
                // p'(σ') = σ' (T_e + c_w T ln(σ'/σ)) is linearised about the step's start σ,
                // where it is σ T_e with slope T_e + c_w T; with s0 ≤ 0 the booked σ' stays
                // positive however stiff the valve.
                let sa = c_0.mul_add(q0 - q[0], sigma);
                let kappa = c_0 * s0;
                let slope = t_e + heat;
                let d = slope.mul_add(sa - sigma, sigma.mul_add(t_e, -pj)) / (R::splat(1.0) - slope * kappa);
                delta = d;
                kappa.mul_add(d, sa)
            } else {
                c_seg.mul_add(q[j - 1] - q[j], sigma)
            };
            let lnr = R::splat(2.0) * (s_new - sigma) / (s_new + sigma);
            let drive = t * lnr;
            let mut t_new = tw;
            for k in 0..NT {
                ts[k] = f.et[k].mul_add(ts[k], f.cw[k] * drive);
                t_new = t_new + ts[k];
            }
            p[j] = s_new * t_new;
        }
        (delta, q[n - 1])
    }

    /// What a step of `dt` needs besides the state: the elements' constants, dt · A/dx,
    /// dt · μ R T, the interior nodes' dt R T / V and node 0's (its volume with the valve
    /// block's).
    #[inline(always)]
    fn step_consts<R: Real>(&self, dt: R) -> (ElementConsts, R, R, R, R) {
        let k = ElementConsts { re_per_q: self.d_m / (self.area_m2 * self.mu_pa_s), dd: 2.0 * self.d_m * self.d_m };
        let gain = dt * R::splat(self.area_m2 / self.dx_m);
        let brake = dt * R::splat(self.mu_pa_s) * R::splat(self.rt);
        let c = dt * R::splat(self.rt) / R::splat(self.v_seg_m3);
        let c0 = dt * R::splat(self.rt) / R::splat(self.v_seg_m3 + self.manifold_m3);
        (k, gain, brake, c, c0)
    }
}

/// Node 0's implicit update: δ = c (q0 − q_out) / (1 − c s0) for the valves' flow q0 + s0 δ.
#[inline(always)]
fn manifold<R: Real>(c: R, q0: R, s0: R, q_out: R) -> R {
    c * (q0 - q_out) / (R::splat(1.0) - c * s0)
}

/// An interior node's update from the flows in and out of it.
#[inline(always)]
fn node<R: Real>(c: R, q_in: R, q_out: R, p: R) -> R {
    c.mul_add(q_in - q_out, p)
}

/// Lanes of the line's element update (a pack spans 2 AVX2 or 1 AVX-512 register).
const LANES: usize = 8;

/// What an element's flow update needs besides its state and the step (see [`Line::advance`]).
#[derive(Clone, Copy)]
struct ElementConsts {
    /// Re per unit mass flow, D/(A μ), s/kg.
    re_per_q: f64,
    /// 2 D², m².
    dd: f64,
}

impl ElementConsts {
    /// The element's new mass flow from its flow `q` and the pressures `pa` upstream and `pb`
    /// downstream, over a step whose dt · A/dx is `gain` and dt · μ R T is `brake`.
    #[inline(always)]
    fn flow<R: Real>(&self, q: R, pa: R, pb: R, gain: R, brake: R) -> R {
        let (num, d2) = friction_fraction(q.abs() * R::splat(self.re_per_q));
        let dd_p = R::splat(self.dd) * (R::splat(0.5) * (pa + pb)).max(R::splat(1.0)) * d2;
        gain.mul_add(pa - pb, q) * dd_p / brake.mul_add(num, dd_p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_metre_tube_delays_5_8_ms() {
        let t = Tube::new(&TubeParams::default(), 0.3, 293.15);
        assert!((t.delay_s - 0.00583).abs() < 1e-4, "{}", t.delay_s);
        assert!((t.volume_m3 - 25.13e-6).abs() < 0.1e-6);
        // 4 mm × 2 m of tube conducts ≈ 0.6–0.8 dm³/(s·bar): the same order as the valve.
        let c = t.conductance_m3_s_pa / 1e-8;
        assert!((0.5..1.0).contains(&c), "tube C = {c} dm³/(s·bar)");
    }

    #[test]
    fn longer_thinner_tubes_conduct_less() {
        let base = Tube::new(&TubeParams::default(), 0.3, 293.15).conductance_m3_s_pa;
        let long = Tube::new(&TubeParams { length_m: 8.0, ..Default::default() }, 0.3, 293.15).conductance_m3_s_pa;
        let thin = Tube::new(&TubeParams { inner_diameter_mm: 2.0, ..Default::default() }, 0.3, 293.15).conductance_m3_s_pa;
        assert!((long / base - 0.5).abs() < 1e-12, "C ∝ 1/√L");
        assert!((thin / base - 2f64.powf(-2.5)).abs() < 1e-12, "C ∝ D^2.5");
    }

    /// Laminar 64/Re below 2300, the smooth-wall turbulent value above 4000 (Moody: f ≈ 0.031 at
    /// Re = 10⁴, 0.018 at 10⁵), and no jump in between.
    #[test]
    fn friction_factor_follows_moody_and_blends_continuously() {
        assert_eq!(friction_f_re(10.0), 64.0);
        assert!((friction_f_re(2000.0) / 2000.0 - 0.032).abs() < 1e-12);
        let f4 = friction_f_re(1e4) / 1e4;
        assert!((f4 - 0.0309).abs() < 0.001, "f(1e4) = {f4}");
        let f5 = friction_f_re(1e5) / 1e5;
        assert!((f5 - 0.0180).abs() < 0.001, "f(1e5) = {f5}");
        let mut prev = friction_f_re(RE_LAMINAR - 1.0);
        let mut re = RE_LAMINAR - 1.0;
        while re < RE_TURBULENT + 10.0 {
            re += 1.0;
            let x = friction_f_re(re);
            assert!((x - prev).abs() < 0.1, "f·Re jumps by {} at Re = {re}", x - prev);
            prev = x;
        }
    }

    #[test]
    fn sutherland_viscosity_at_20_c() {
        assert!((air_viscosity_pa_s(293.15) - 1.813e-5).abs() < 0.01e-5);
    }

    /// One segment discharging through its element into a fixed pressure is a series RLC:
    /// L q̇ = Δp − R q, C ṗ = −q with R = 32 μ dx/(ρ D² A) (laminar), L = dx/A, C = V/(R T).
    /// Its closed-form response x(t) = (p − p_ch)/(p0 − p_ch) is matched in the underdamped
    /// (4 mm) and the overdamped, RC-like (0.5 mm) regime.
    #[test]
    fn one_segment_matches_closed_form_rlc_response() {
        for d_mm in [4.0, 0.5] {
            let line = Line::new(&TubeParams { segments: 1, inner_diameter_mm: d_mm, ..Default::default() }, 293.15);
            let p_ch = 100e3;
            let dp0 = 50.0;
            let mut s = LineState::at_rest(1, p_ch + dp0);
            s.q[0] = 0.0;
            let rho = p_ch / line.rt;
            let r = 32.0 * line.mu_pa_s * line.dx_m / (rho * line.d_m * line.d_m * line.area_m2);
            let l = line.dx_m / line.area_m2;
            let c = line.v_seg_m3 / line.rt;
            let w0 = 1.0 / (l * c).sqrt();
            let zeta = 0.5 * r * (c / l).sqrt();
            let x = |t: f64| {
                if zeta < 1.0 {
                    let wd = w0 * (1.0 - zeta * zeta).sqrt();
                    (-zeta * w0 * t).exp() * ((wd * t).cos() + zeta * w0 / wd * (wd * t).sin())
                } else {
                    let k = w0 * (zeta * zeta - 1.0).sqrt();
                    let (r1, r2) = (-zeta * w0 + k, -zeta * w0 - k);
                    (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r2 - r1)
                }
            };
            // Three periods (underdamped) or three slow time constants (overdamped).
            let slow = if zeta < 1.0 { zeta * w0 } else { zeta * w0 - w0 * (zeta * zeta - 1.0).sqrt() };
            let t_end = if zeta < 1.0 { 3.0 * std::f64::consts::TAU / w0 } else { 3.0 / slow };
            let dt = 1.0 / (1000.0 * w0.max(2.0 * zeta * w0));
            let steps = (t_end / dt).round() as usize;
            let mut worst: f64 = 0.0;
            for k in 1..=steps {
                line.advance(&mut s, 0.0, 0.0, p_ch, dt);
                let got = (s.p[0] - p_ch) / dp0;
                worst = worst.max((got - x(k as f64 * dt)).abs());
                assert!(line.reynolds(s.q[0]) < RE_LAMINAR);
            }
            assert!(worst < 5e-3, "D = {d_mm} mm (ζ = {zeta:.3}): worst |x − x_exact| = {worst:.2e}");
        }
    }

    /// A closed line (no valve flow, chamber end at the same pressure as a pulse's base) keeps
    /// its mass exactly while a pressure pulse rings along it.
    #[test]
    fn closed_line_conserves_mass_exactly_in_the_interior() {
        let line = Line::new(&TubeParams::default(), 293.15);
        let mut s = LineState::at_rest(line.n, 150e3);
        s.p[0] = 160e3;
        let mut delivered = 0.0;
        let m0 = line.mass_kg(&s);
        let dt = line.max_dt_s();
        for _ in 0..2000 {
            let (_, q) = line.advance(&mut s, 0.0, 0.0, 150e3, dt);
            delivered += q * dt;
        }
        let m1 = line.mass_kg(&s);
        assert!((m0 - m1 - delivered).abs() < 1e-15 * m0.max(1.0) + 1e-18, "{m0} − {m1} ≠ {delivered}");
    }

    /// The fitted modes are the theory's shear ratio and compliance to within a per cent
    /// over x ≤ 10⁴ (a 4 mm bore to about 1 kHz at 2 bar), with the low- and high-frequency
    /// limits held exactly.
    #[test]
    fn the_modes_are_the_theory_to_a_fraction_of_a_percent() {
        use super::super::line_theory::{shear_ratio, thermal_ratio, C64};
        let beta = (GAMMA_AIR - 1.0) / GAMMA_AIR;
        let (mut worst_z, mut worst_y): (f64, f64) = (0.0, 0.0);
        for i in 0..=600 {
            let x = C64::new(0.0, 10f64.powf(-2.0 + 6.0 * i as f64 / 600.0));
            let zeta: C64 = C64::new(8.0, 0.0) + x + FRICTION_MODES.iter().map(|&(n, m)| x / (x + n) * m).sum::<C64>();
            let g: C64 = THERMAL_MODES.iter().map(|&(r, c)| x / (x + r) * c).sum();
            worst_z = worst_z.max((zeta / shear_ratio(x) - 1.0).norm());
            let one = C64::new(1.0, 0.0);
            worst_y = worst_y.max((one / ((one + g) * (one - thermal_ratio(x) * beta)) - 1.0).norm());
        }
        assert!(worst_z < 0.007, "shear: {worst_z}");
        assert!(worst_y < 0.006, "compliance: {worst_y}");
        let inertance: f64 = FRICTION_MODES.iter().map(|&(n, m)| m / n).sum();
        assert!((inertance - 1.0 / 3.0).abs() < 1e-9, "{inertance}");
        let (adiabatic, slope): (f64, f64) = THERMAL_MODES.iter().fold((0.0, 0.0), |(s, t), &(r, c)| (s + c, t + c / r));
        assert!((adiabatic - (GAMMA_AIR - 1.0)).abs() < 1e-8 && (slope - beta / 8.0).abs() < 1e-8, "{adiabatic} {slope}");
        // The first of each is the bore's slowest mode, exactly.
        assert!((FRICTION_MODES[0].0 - 5.135_622_301_840_683f64.powi(2)).abs() < 1e-9);
    }

    /// The modes' factors over a step are the exponentials they stand for, whatever the density.
    #[test]
    fn mode_factors_are_the_exponentials() {
        let line = Line::new(&TubeParams { losses: LineLosses::FrequencyDependent, ..Default::default() }, 293.15);
        for p in [2e3, 101_325.0, 1e6] {
            let dt = line.max_dt_s();
            let f = line.mode_factors(p, dt);
            let u = line.mu_pa_s * line.rt / p * dt / (0.25 * line.d_m * line.d_m);
            for (k, &(n, m)) in FRICTION_MODES.iter().enumerate() {
                let a = n * u;
                assert!((f.e[k] - (-a).exp()).abs() < 1e-13, "p = {p}, mode {k}");
                assert!((f.w[k] / (-(-a).exp_m1() / a) - 1.0).abs() < 1e-12);
                assert!((f.mw[k] - m * f.w[k]).abs() < 1e-12 * m);
            }
            let c1: f64 = FRICTION_MODES.iter().map(|&(n, m)| m * (1.0 - (-(-n * u).exp_m1() / (n * u))) / (n * u)).sum();
            assert!((f.c1 / c1 - 1.0).abs() < 1e-10, "p = {p}: C1 {} against {c1}", f.c1);
            for (k, &(r, c)) in THERMAL_MODES.iter().enumerate() {
                let a = r * u / PRANDTL_AIR;
                assert!((f.et[k] - (-a).exp()).abs() < 1e-13, "p = {p}, conduction mode {k}");
                assert!((f.cw[k] / (c * -(-a).exp_m1() / a) - 1.0).abs() < 1e-10, "p = {p}, conduction mode {k}");
            }
            assert!(f.c_w >= 0.0 && f.c_w < GAMMA_AIR - 1.0);
        }
    }

    /// A closed line with frequency-dependent losses keeps its mass exactly while a pulse rings
    /// along it and its nodes heat and cool, and comes to rest at the wall temperature.
    #[test]
    fn a_closed_frequency_dependent_line_conserves_mass_and_relaxes_to_the_wall() {
        let line = Line::new(&TubeParams { losses: LineLosses::FrequencyDependent, ..Default::default() }, 293.15);
        let mut s = line.at_rest(150e3);
        s.p[0] = 170e3;
        let m0 = line.mass_kg(&s);
        let dt = line.max_dt_s();
        let mut delivered = 0.0;
        for _ in 0..4000 {
            let (_, q) = line.advance(&mut s, 0.0, 0.0, 150e3, dt);
            delivered += q * dt;
            assert!(s.th.iter().all(|t| t.abs() < 10.0));
        }
        let m1 = line.mass_kg(&s);
        assert!((m0 - m1 - delivered).abs() < 1e-13 * m0, "{m0} − {m1} ≠ {delivered}");
        // The ringing has decayed into the chamber's fixed pressure, the gas at the wall's temperature.
        let t_max = s.th.chunks(NT).map(|c| c.iter().sum::<f64>().abs()).fold(0.0, f64::max);
        assert!(t_max < 0.01, "node temperatures {t_max} K off the wall");
        assert!(s.p.iter().all(|p| (p - 150e3).abs() < 5.0), "{:?}", s.p);
    }

    /// The frequency-dependent step is the same bits for one line and for a pack of lines lane
    /// by lane (each lane its own state and mean pressure).
    #[test]
    fn the_frequency_dependent_step_is_the_same_for_a_pack() {
        let line = Line::new(&TubeParams { losses: LineLosses::FrequencyDependent, segments: 7, ..Default::default() }, 293.15);
        let n = line.n;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut uniform = || rng.random::<f64>();
        const L: usize = 8;
        let mut states: Vec<LineState> = (0..L).map(|_| line.at_rest(101_325.0)).collect();
        for st in &mut states {
            for j in 0..n {
                st.p[j] = 101_325.0 + 300e3 * uniform();
                st.q[j] = (uniform() - 0.5) * 10f64.powf(-7.0 + 5.0 * uniform());
            }
            st.y.iter_mut().for_each(|v| *v = (uniform() - 0.5) * 1e-4);
            st.th.iter_mut().for_each(|v| *v = (uniform() - 0.5) * 20.0);
        }
        // Each lane its own valve flow, slope, chamber pressure and step.
        let inputs: Vec<[f64; 4]> = (0..L)
            .map(|_| {
                [1e-3 * (uniform() - 0.5), -1e-8 * uniform(), 101_325.0 + 300e3 * uniform(), line.max_dt_s() * (0.5 + 0.5 * uniform())]
            })
            .collect();
        let lane_of = |i: usize| F64s::<L>(std::array::from_fn(|l| inputs[l][i]));
        let lanes = |f: &dyn Fn(&LineState) -> &[f64], len: usize| -> Vec<F64s<L>> {
            (0..len).map(|k| F64s(std::array::from_fn(|l| f(&states[l])[k]))).collect()
        };
        let (mut p, mut q) = (lanes(&|s| &s.p, n), lanes(&|s| &s.q, n));
        let (mut y, mut th) = (lanes(&|s| &s.y, n * NF), lanes(&|s| &s.th, n * NT));
        let f = line.mode_factors(line.mean_pressure(&p), lane_of(3));
        let r = line.advance_modes(&mut p, &mut q, &mut y, &mut th, &f, lane_of(0), lane_of(1), lane_of(2), lane_of(3));
        for (l, st) in states.iter_mut().enumerate() {
            let [q0, s0, p_ch, dt] = inputs[l];
            let one = line.advance(st, q0, s0, p_ch, dt);
            assert_eq!((one.0.to_bits(), one.1.to_bits()), (r.0 .0[l].to_bits(), r.1 .0[l].to_bits()));
            for j in 0..n {
                assert_eq!((st.p[j].to_bits(), st.q[j].to_bits()), (p[j].0[l].to_bits(), q[j].0[l].to_bits()), "lane {l}, node {j}");
            }
            assert!(st.y.iter().zip(&y).all(|(a, b)| a.to_bits() == b.0[l].to_bits()));
            assert!(st.th.iter().zip(&th).all(|(a, b)| a.to_bits() == b.0[l].to_bits()));
        }
    }

    /// Node 0 under a valve far stiffer than its half cell (a choked exhaust, q0 = −K p0, s0 = −K,
    /// at K dt R T/V0 up to 100): every step its pressure stays positive and below the line's,
    /// and the valve's booked flow q0 + s0 δ = −K (p0 + δ) is an outflow, as the
    /// quasi-steady node's p/(1 + K dt R T/V0) would have it (at ratio ≤ 1 within 10 % of it, the
    /// gas's expansion cooling it a little further).
    #[test]
    fn node_0_under_a_stiff_valve_stays_positive() {
        let line = Line::new(&TubeParams { losses: LineLosses::FrequencyDependent, ..Default::default() }, 293.15);
        let dt = line.max_dt_s();
        for ratio in [0.5, 1.0, 2.0, 3.0, 10.0, 100.0] {
            let k = ratio * line.node0_volume_m3() / (dt * line.rt);
            let mut s = line.at_rest(6e5);
            for step in 0..50 {
                let p0 = s.p[0];
                let (d, _) = line.advance(&mut s, -k * p0, -k, 6e5, dt);
                assert!(p0 + d > 0.0, "ratio {ratio}, step {step}: the valve booked air inward");
                assert!(s.p.iter().all(|&p| p > 0.0 && p.is_finite()), "ratio {ratio}, step {step}: {:?}", s.p);
                assert!(s.p[0] < 6e5, "ratio {ratio}, step {step}: node 0 at {}", s.p[0]);
                if step == 0 && ratio <= 1.0 {
                    let iso = p0 / (1.0 + ratio);
                    assert!(s.p[0] <= iso * 1.001 && s.p[0] > 0.9 * iso, "ratio {ratio}: {} against {iso}", s.p[0]);
                }
            }
        }
    }

    /// A stiff steady friction (a 0.5 mm bore near vacuum, or one segment) decays without the
    /// trapezoid's alternating sign: the θ-method takes over where λ = 8 f ν dt/r0² > 2.
    #[test]
    fn a_stiff_friction_decays_without_flipping_sign() {
        for (segments, p) in [(1, 101_325.0), (16, 11e3)] {
            let line = Line::new(
                &TubeParams { losses: LineLosses::FrequencyDependent, inner_diameter_mm: 0.5, segments, ..Default::default() },
                293.15,
            );
            let mut s = line.at_rest(p);
            s.q.iter_mut().for_each(|q| *q = 1e-9);
            let dt = line.max_dt_s() * 20.0;
            let nu = line.mu_pa_s * line.rt / p;
            assert!(8.0 * nu * dt / (0.25 * line.d_m * line.d_m) > 2.0, "the case is stiff");
            let q_before = s.q[0];
            line.advance(&mut s, 0.0, 0.0, p, dt);
            assert!(s.q[0] >= 0.0 && s.q[0] < q_before, "{segments} segments at {p} Pa: {q_before} → {}", s.q[0]);
        }
    }

    /// The logarithm of the friction law is libm's to a few ulp over the range Re takes.
    #[test]
    fn ln_matches_libm_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        let mut x = 1.0f64;
        while x < 1e12 {
            for y in [x, x * std::f64::consts::SQRT_2, x.next_up(), (x * std::f64::consts::SQRT_2).next_down()] {
                let err = (ln_ge1(y) - y.ln()).abs() / y.ln().max(f64::EPSILON);
                worst = worst.max(err);
            }
            x *= 1.013;
        }
        assert!(worst < 4.0 * f64::EPSILON, "worst relative error {worst:.2e}");
        assert_eq!(ln_ge1(1.0), 0.0);
    }

    /// The branch-free friction law is the libm form of the same law to rounding, laminar,
    /// blended and turbulent.
    #[test]
    fn friction_law_is_the_libm_form_to_rounding() {
        let libm_form = |re: f64| {
            let turbulent = |re: f64| re / (-1.8 * (6.9 / re).log10()).powi(2);
            if re <= RE_LAMINAR {
                64.0
            } else if re >= RE_TURBULENT {
                turbulent(re)
            } else {
                let s = (re - RE_LAMINAR) / (RE_TURBULENT - RE_LAMINAR);
                let w = s * s * (3.0 - 2.0 * s);
                (1.0 - w) * 64.0 + w * turbulent(re)
            }
        };
        let mut re = 0.0;
        while re < 1e7 {
            let (a, b) = (friction_f_re(re), libm_form(re));
            assert!((a / b - 1.0).abs() < 1e-13, "Re = {re}: {a} vs {b}");
            re = re * 1.01 + 1.0;
        }
    }

    /// The packed element update is the scalar one bit for bit, in laminar, transitional and
    /// turbulent elements, for every segment count, in the portable, AVX2 and AVX-512 builds.
    #[test]
    fn the_packed_line_step_is_the_scalar_one_bit_for_bit() {
        // Element by element (the layout of a pack of plants, here one plant).
        fn one_by_one(line: &Line, s: &mut LineState, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64) {
            line.advance_lanes(&mut s.p, &mut s.q, q0, s0, p_ch, dt)
        }
        // The one-denominator flow is the textbook (q + dt (A/dx) Δp)/(1 + dt g) to rounding.
        {
            let line = Line::new(&TubeParams::default(), 293.15);
            let mut a = LineState::at_rest(line.n, 101_325.0);
            a.p[0] = 250e3;
            a.q[0] = 4e-4;
            let (pa, pb, dt) = (a.p[0], a.p[1], line.max_dt_s());
            let textbook = (a.q[0] + dt * line.area_m2 / line.dx_m * (pa - pb)) / (1.0 + dt * line.friction_rate(a.q[0], 0.5 * (pa + pb)));
            line.advance(&mut a, 0.0, 0.0, 101_325.0, dt);
            assert!((a.q[0] / textbook - 1.0).abs() < 1e-14, "{} vs {textbook}", a.q[0]);
        }
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut uniform = || rng.random::<f64>();
        let (mut laminar, mut turbulent) = (0, 0);
        for segments in [1, 3, 7, 8, 9, 16, 17, 31, 32] {
            let line = Line::new(&TubeParams { segments, ..TubeParams::default() }, 293.15);
            let mut state = LineState::at_rest(segments, 101_325.0);
            for j in 0..segments {
                state.p[j] = 101_325.0 + 400e3 * uniform();
                // Flows from creeping to well past Re = 4000 (≈ 1e-3 kg/s in the 4 mm bore).
                state.q[j] = (uniform() - 0.5) * 10f64.powf(-7.0 + 5.0 * uniform());
                if line.reynolds(state.q[j]) < RE_LAMINAR {
                    laminar += 1;
                } else {
                    turbulent += 1;
                }
            }
            let (q0, s0, p_ch, dt) = (1e-3 * (uniform() - 0.5), -1e-8 * uniform(), 101_325.0 + 300e3 * uniform(), line.max_dt_s());
            let mut a = state.clone();
            let ra = one_by_one(&line, &mut a, q0, s0, p_ch, dt);
            let mut builds: Vec<(&str, (f64, f64), LineState)> = Vec::new();
            let mut b = state.clone();
            builds.push(("portable", line.advance(&mut b, q0, s0, p_ch, dt), b));
            #[cfg(target_arch = "x86_64")]
            for isa in [crate::isa::Isa::Avx2, crate::isa::Isa::Avx512] {
                if crate::isa::supported() as u8 >= isa as u8 {
                    let mut c = state.clone();
                    // SAFETY: the CPU supports the build (checked just above).
                    let r = unsafe {
                        if isa == crate::isa::Isa::Avx2 {
                            line.advance_avx2(&mut c, q0, s0, p_ch, dt)
                        } else {
                            line.advance_avx512(&mut c, q0, s0, p_ch, dt)
                        }
                    };
                    builds.push((if isa == crate::isa::Isa::Avx2 { "avx2" } else { "avx512" }, r, c));
                }
            }
            for (name, r, st) in &builds {
                assert_eq!((ra.0.to_bits(), ra.1.to_bits()), (r.0.to_bits(), r.1.to_bits()), "{name}");
                for j in 0..segments {
                    assert_eq!(
                        (a.p[j].to_bits(), a.q[j].to_bits()),
                        (st.p[j].to_bits(), st.q[j].to_bits()),
                        "{name}: N = {segments}, element {j}"
                    );
                }
            }
        }
        assert!(laminar > 10 && turbulent > 10, "both regimes drawn ({laminar} laminar, {turbulent} not)");
    }
}
