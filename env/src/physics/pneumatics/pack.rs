//! The pneumatic chain of a pack of plants, one per lane of [`Pack`]: the same kernels as one
//! plant's (`PneumaticModel::lines_kernel`, [`PneumaticModel::stages`]) instantiated over
//! lanes, with the lines held node by node and element by element, each a pack (structure of
//! arrays). The plants of a pack share one [`PneumaticModel`] (one structure and one set of
//! values); each lane has its own state and its own clock. What is each plant's own logic (the
//! controller's ticks, the PWM windows, the sensors) stays with the plant, and its results enter
//! the kernel as lanes.

use super::{Drive, GasStages, GasState, LineStore, PneumaticModel, MAX_CHAMBERS};
use crate::lanes::{F64s, Real};
use crate::physics::pneumatics::tube::{Line, ModeFactors, NF, NT};

/// Plants per pack: one AVX-512 register of f64, two AVX2 ones.
pub const PACK: usize = 8;

/// A pack's lane type.
pub type Pack = F64s<PACK>;

/// The lines of a pack: node pressures and element flows of chamber i's line at
/// `i · segments + j`, and with frequency-dependent losses the modes' states at
/// `(i · segments + j) · NF + k` and `… · NT + k`, each a pack.
pub struct PackLines<'a> {
    /// Node absolute pressures, Pa.
    pub p: &'a mut [Pack],
    /// Element mass flows, kg/s.
    pub q: &'a mut [Pack],
    /// Shear modes' excess flows (empty when quasi-steady), kg/s.
    pub y: &'a mut [Pack],
    /// Conduction modes' temperature excesses (empty when quasi-steady), K.
    pub th: &'a mut [Pack],
    /// Segments per line.
    pub segments: usize,
}

impl LineStore<Pack> for PackLines<'_> {
    #[inline(always)]
    fn node0(&self, i: usize) -> Pack {
        self.p[i * self.segments]
    }
    #[inline(always)]
    fn step(&mut self, line: &Line, i: usize, q0: Pack, s0: Pack, p_ch: Pack, dt: Pack) -> (Pack, Pack) {
        let r = i * self.segments..(i + 1) * self.segments;
        line.advance_lanes(&mut self.p[r.clone()], &mut self.q[r], q0, s0, p_ch, dt)
    }
    #[inline(always)]
    fn mean_pressure(&self, line: &Line, i: usize) -> Pack {
        line.mean_pressure(&self.p[i * self.segments..(i + 1) * self.segments])
    }
    #[inline(always)]
    fn step_modes(&mut self, line: &Line, i: usize, f: &ModeFactors<Pack>, q0: Pack, s0: Pack, p_ch: Pack, dt: Pack) -> (Pack, Pack) {
        let n = self.segments;
        let r = i * n..(i + 1) * n;
        let (ry, rt) = (i * n * NF..(i + 1) * n * NF, i * n * NT..(i + 1) * n * NT);
        line.advance_modes(&mut self.p[r.clone()], &mut self.q[r], &mut self.y[ry], &mut self.th[rt], f, q0, s0, p_ch, dt)
    }
}

/// What a pack's substep takes besides its state: each lane's [t0, t1], the valves' open
/// fractions (inlet, outlet) of chamber i over line step j at `open[i · line_substeps + j]`, the
/// chambers' variable volumes and rates at the substep's start (`at0`) and end (`at1`), and the
/// substep h.
pub struct SubstepInputs<'a> {
    /// Each lane's substep start and end, s.
    pub t: (Pack, Pack),
    /// The on-off valves' open fractions over each line step.
    pub open: &'a [[Pack; 2]],
    /// Volumes (m³) and rates (m³/s) at the substep's start.
    pub at0: (&'a [Pack; MAX_CHAMBERS], &'a [Pack; MAX_CHAMBERS]),
    /// Volumes and rates at its end.
    pub at1: (&'a [Pack; MAX_CHAMBERS], &'a [Pack; MAX_CHAMBERS]),
    /// The substep, s.
    pub h: f64,
}

impl PneumaticModel {
    crate::isa_dispatch! {
        /// One substep of a pack's gas (each lane on its own clock): the segmented lines
        /// sub-cycled with the valves' open fractions, then Heun's stages into `ws`
        /// ([`PneumaticModel::stages`]), on the widest instruction set this CPU has.
        pub(crate) fn pack_substep / pack_substep_avx2 / pack_substep_avx512 = pack_substep_body(&self, lines: &mut PackLines<'_>, y: &GasState<Pack>, inputs: &SubstepInputs<'_>, drive: &mut Drive<Pack>, ws: &mut GasStages<Pack>)
    }

    #[inline(always)]
    fn pack_substep_body(
        &self,
        lines: &mut PackLines<'_>,
        y: &GasState<Pack>,
        inputs: &SubstepInputs<'_>,
        drive: &mut Drive<Pack>,
        ws: &mut GasStages<Pack>,
    ) {
        if self.tube_model == super::TubeModel::Segmented {
            let k = self.line_substeps;
            let open = inputs.open;
            self.lines_kernel(lines, y, inputs.t.0, inputs.t.1, |i, j, _, _| (open[i * k + j][0], open[i * k + j][1]), drive);
        }
        self.stages(y, drive, inputs.at0, inputs.at1, inputs.h, ws);
    }
}

impl<R: Real> GasState<R> {
    /// The chamber pressures' and the reservoirs' finiteness and positivity, lane by lane: where
    /// a lane is false, the per-plant checks report it.
    #[inline(always)]
    pub fn sound(&self, n: usize) -> R::Mask {
        let zero = R::splat(0.0);
        let mut ok = self.p_supply.gt(zero) & self.p_supply.finite() & self.p_vacuum.gt(zero) & self.p_vacuum.finite();
        for i in 0..n {
            ok = ok & self.p[i].gt(zero) & self.p[i].finite() & self.m[i].finite();
        }
        ok
    }
}

impl GasState<Pack> {
    /// Lane `l`: one plant's gas state.
    #[inline]
    pub fn lane(&self, l: usize) -> GasState {
        GasState {
            p: self.p.map(|x| x.0[l]),
            m: self.m.map(|x| x.0[l]),
            p_supply: self.p_supply.0[l],
            p_vacuum: self.p_vacuum.0[l],
            supplied_kg: self.supplied_kg.0[l],
            exhausted_kg: self.exhausted_kg.0[l],
            pumped_in_kg: self.pumped_in_kg.0[l],
            pumped_out_kg: self.pumped_out_kg.0[l],
        }
    }

    /// Sets lane `l` to one plant's gas state.
    #[inline]
    pub fn set_lane(&mut self, l: usize, g: &GasState) {
        for i in 0..MAX_CHAMBERS {
            self.p[i].0[l] = g.p[i];
            self.m[i].0[l] = g.m[i];
        }
        self.p_supply.0[l] = g.p_supply;
        self.p_vacuum.0[l] = g.p_vacuum;
        self.supplied_kg.0[l] = g.supplied_kg;
        self.exhausted_kg.0[l] = g.exhausted_kg;
        self.pumped_in_kg.0[l] = g.pumped_in_kg;
        self.pumped_out_kg.0[l] = g.pumped_out_kg;
    }
}
