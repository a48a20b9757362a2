//! Tubes between the valve manifold and a chamber: a line of lumped segments (volume, inertance,
//! Reynolds-dependent friction), or the cheap model (a pure delay plus a series conductance).

use serde::{Deserialize, Serialize};

use crate::consts::{RHO0_ANR, R_AIR};
use crate::lanes::{F64s, Real};

/// Most segments a line may have; fixed-size arrays keep the per-substep path allocation-free.
pub const MAX_SEGMENTS: usize = 32;

/// Reynolds number below which the flow is laminar (f = 64/Re), and above which the turbulent law
/// holds alone; between, the two friction laws are blended smoothly (Moody's transition region).
pub const RE_LAMINAR: f64 = 2300.0;
/// Reynolds number at which the turbulent friction law takes over completely.
pub const RE_TURBULENT: f64 = 4000.0;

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

crate::param_table! {
    /// The tube from the valve manifold to each chamber (one per chamber, shared by its inlet and outlet valves).
    pub struct TubeParams {
        /// Line model: `segmented` (a line of lumped segments; the ExtenSA rig's) or `delay` (pure delay + series conductance, the cheaper generic default; see docs/pneumatics.md for what it leaves out).
        model: TubeModel = TubeModel::Delay;
        /// Number of lumped segments of the segmented line (convergence study in docs/pneumatics.md: 16 is within 0.5 % of 32).
        segments: usize = 16, range = [1, 32];
        /// Tube length. 0 removes the tube (no delay, resistance or volume).
        length_m: f64 = 2.0, range = [0.0, 50.0], unit = "m";
        /// Inner diameter.
        inner_diameter_mm: f64 = 4.0, range = [0.5, 50.0], unit = "mm";
        /// Darcy friction factor of the delay model only (Blasius at Re ≈ 10⁴: 0.032); the segmented line takes it from the Reynolds number.
        friction_factor: f64 = 0.032, range = [0.005, 0.2];
        /// Speed of sound of the delay model only (its delay is length / speed); in the segmented line the wave speed emerges (isothermal: √(R T) ≈ 290 m/s).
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

/// The segmented line in SI units: N isothermal nodes (segment volumes) joined by N elements
/// (inertance dx/A and Darcy friction); node 0 is at the valve manifold, element N − 1 ends in
/// the chamber.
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
    /// R·T of the (isothermal) line gas, J/kg.
    pub rt: f64,
    /// Dynamic viscosity, Pa·s.
    pub mu_pa_s: f64,
    /// Isothermal wave speed √(R T), m/s.
    pub wave_speed_m_s: f64,
}

/// The state of one line: node pressures and element mass flows, one of each per segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LineState {
    /// Node absolute pressures, Pa (node 0 at the manifold).
    pub p: Box<[f64]>,
    /// Mass flow of element j from node j to node j + 1 (the last into the chamber), kg/s.
    pub q: Box<[f64]>,
}

impl LineState {
    /// A line of `n` segments at rest at pressure `p`.
    pub fn at_rest(n: usize, p: f64) -> Self {
        Self { p: vec![p; n].into_boxed_slice(), q: vec![0.0; n].into_boxed_slice() }
    }

    /// Bytes this state owns on the heap.
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.p) + std::mem::size_of_val(&*self.q)
    }
}

impl Line {
    /// The line of a tube with `segments` segments at gas temperature `t_k`.
    pub fn new(p: &TubeParams, t_k: f64) -> Self {
        let n = p.segments.clamp(1, MAX_SEGMENTS);
        let d = p.inner_diameter_mm * 1e-3;
        let area = std::f64::consts::PI * d * d / 4.0;
        let dx = p.length_m / n as f64;
        let rt = R_AIR * t_k;
        Self {
            n,
            dx_m: dx,
            area_m2: area,
            d_m: d,
            v_seg_m3: area * dx,
            manifold_m3: p.manifold_volume_ml * 1e-6,
            rt,
            mu_pa_s: air_viscosity_pa_s(t_k),
            wave_speed_m_s: rt.sqrt(),
        }
    }

    /// Total internal volume (the segments and the valve block's), m³.
    pub fn volume_m3(&self) -> f64 {
        self.v_seg_m3 * self.n as f64 + self.manifold_m3
    }

    /// Largest time step of the explicit (symplectic Euler) wave update. c·dt/dx ≤ 1 is the
    /// staggered scheme's stability limit; the line runs at 0.4 of it, for accuracy (the scheme
    /// is first order in dt, so the line's step is kept independent of the plant's substep: at
    /// the default 16 segments a 0.5 ms substep and a 0.25 ms one both give the line 0.17 ms steps).
    pub fn max_dt_s(&self) -> f64 {
        0.4 * self.dx_m / self.wave_speed_m_s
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

    /// Air held by the line, kg.
    pub fn mass_kg(&self, s: &LineState) -> f64 {
        s.p[..self.n].iter().sum::<f64>() * self.v_seg_m3 / self.rt + s.p[0] * self.manifold_m3 / self.rt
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
    #[inline]
    pub fn advance(&self, s: &mut LineState, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64) {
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
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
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
