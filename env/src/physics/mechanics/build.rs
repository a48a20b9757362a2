//! Construction of the arm model from its parameter tables: the segments' laws with their
//! manufacturing spread, the lumped masses and plate inertias, the hook, the schedule (payload
//! events, pulses, the hand), then the checks of [`super::checks`].

use super::*;

/// A 3-vector quantity (base frame) and the section end it acts at (1 = the first from the
/// base, 0 = the last), checked: three components, a section the arm has. Returns the vector
/// and the 0-based end index.
pub(crate) fn vector_at_section(
    vector: Quantity,
    v: &[f64],
    at: Quantity,
    section: usize,
    sections: usize,
) -> std::result::Result<(V3, usize), PhysicsError> {
    if v.len() != 3 {
        return Err(PhysicsError::inconsistent(&[vector], format!("needs 3 components (x, y, z), got {}", v.len())));
    }
    if section > sections {
        return Err(PhysicsError::OutOfRange { quantity: at, value: section as f64, min: 0.0, max: sections as f64, unit: "" });
    }
    Ok(([v[0], v[1], v[2]], if section == 0 { sections - 1 } else { section - 1 }))
}

impl ArmModel {
    /// Derives the arm from its parameters; `n_chambers` must match the chamber layout and
    /// `substep_s` is the mechanics' step under `integrator` (checked for it).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        a: &ArmParams,
        payload: &PayloadParams,
        tip: &TipForceParams,
        hand: &hand::HandParams,
        n_chambers: usize,
        substep_s: f64,
        integrator: Integrator,
    ) -> std::result::Result<Self, PhysicsError> {
        let (s, nb) = (a.sections, a.bellows_per_section);
        let want = match a.chamber_span {
            ChamberSpan::AllSections => nb,
            ChamberSpan::OwnSection => nb * s,
        };
        if n_chambers != want {
            // The layout's count: the bellows per section, times the sections when each section
            // has its own chambers.
            let mut quantities = vec![Quantity::ChamberCount, Quantity::BellowsPerSection, Quantity::ChamberSpan];
            let layout = match a.chamber_span {
                ChamberSpan::AllSections => format!("{nb} bellows per section, each chamber spanning all sections"),
                ChamberSpan::OwnSection => {
                    quantities.insert(1, Quantity::Sections);
                    format!("{s} section(s) × {nb} bellows, each section with its own chambers")
                }
            };
            return Err(PhysicsError::inconsistent(
                &quantities,
                format!("the arm's layout ({layout}) needs {want} chambers, the pneumatics have {n_chambers}"),
            ));
        }
        if a.min_length_m >= a.free_length_m || a.max_length_m <= a.free_length_m {
            return Err(PhysicsError::inconsistent(
                &[Quantity::MinLength, Quantity::FreeLength, Quantity::MaxLength],
                format!("need min_length {} < free_length {} < max_length {}", a.min_length_m, a.free_length_m, a.max_length_m),
            ));
        }
        let scale = match a.chamber_span {
            ChamberSpan::AllSections => s as f64,
            ChamberSpan::OwnSection => 1.0,
        };
        // This robot's manufacturing spread, drawn once from its own seed.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.spread_seed);
        let mut draw = || -> f64 { StandardNormal.sample(&mut rng) };
        let blank = Segment {
            law: SpringLaw { k_c: 0.0, k_e: 0.0, x_k: 0.0, w_t: 1.0, x_min: 0.0, x_max: 0.0, k_lc: 0.0, k_le: 0.0, w_l: 1.0 },
            l0: 0.0,
            area: 0.0,
            damping: 0.0,
            creep_k: [0.0; 2],
            loss_k: 0.0,
            slip_k: 0.0,
            slip_f: [0.0; 2],
            slip_d: [0.0; 2],
            chamber: 0,
        };
        for (q, list) in [(Quantity::RadiusPerSection, &a.radius_per_section_m), (Quantity::AreaScalePerSection, &a.area_scale_per_section)]
        {
            if !list.is_empty() && list.len() != s {
                return Err(PhysicsError::inconsistent(&[q, Quantity::Sections], format!("has {} values for {s} sections", list.len())));
            }
        }
        let mut radius = [a.radius_m; MAX_SECTIONS];
        for (r, v) in radius.iter_mut().zip(&a.radius_per_section_m) {
            *r = *v;
        }
        let area_scale = |si: usize| a.area_scale_per_section.get(si).copied().unwrap_or(1.0);
        let mut seg = [[blank; MAX_BELLOWS]; MAX_SECTIONS];
        let mut factors = [[(1.0, 1.0, 0.0); MAX_BELLOWS]; MAX_SECTIONS];
        for (si, row) in factors.iter_mut().enumerate().take(s) {
            for (i, f) in row.iter_mut().enumerate().take(nb) {
                let shared = a.chamber_span == ChamberSpan::AllSections && si > 0;
                *f = if shared {
                    (0.0, 0.0, 0.0)
                } else {
                    (1.0 + a.spread_stiffness * draw(), 1.0 + a.spread_area * draw(), a.spread_length_m * draw())
                };
                let _ = i;
            }
        }
        for si in 0..s {
            for i in 0..nb {
                let (fk, fa, dl) = if a.chamber_span == ChamberSpan::AllSections { factors[0][i] } else { factors[si][i] };
                let (fk, fa) = (fk.max(0.2), fa.max(0.2));
                let l0 = (a.free_length_m + dl) / scale;
                seg[si][i] = Segment {
                    law: SpringLaw {
                        k_c: scale * fk * a.stiffness_compression_n_m,
                        k_e: scale * fk * a.stiffness_extension_n_m,
                        x_k: a.stiffening_onset_m / scale,
                        w_t: a.stiffening_width_m / scale,
                        x_min: a.min_length_m / scale - l0,
                        x_max: a.max_length_m / scale - l0,
                        k_lc: scale * a.limit_stiffness_n_m,
                        k_le: scale * a.limit_stiffness_n_m,
                        w_l: a.limit_width_m / scale,
                    },
                    l0,
                    area: fa * area_scale(si) * a.effective_area_cm2 * 1e-4,
                    damping: scale * a.damping_n_s_m,
                    creep_k: [scale * fk * a.creep_fast_stiffness_n_m, scale * fk * a.creep_slow_stiffness_n_m],
                    loss_k: 0.0,
                    slip_k: scale * a.slip_stiffness_n_m,
                    slip_f: [a.slip_force_small_n, a.slip_force_large_n],
                    slip_d: [a.slip_force_small_n, a.slip_force_large_n].map(|f| {
                        let k = scale * a.slip_stiffness_n_m;
                        if k > 0.0 {
                            f / k
                        } else {
                            0.0
                        }
                    }),
                    chamber: if a.chamber_span == ChamberSpan::AllSections { i } else { si * nb + i },
                };
            }
        }
        let mut cos_t = [0.0; MAX_BELLOWS];
        let mut sin_t = [0.0; MAX_BELLOWS];
        for i in 0..nb {
            let th = std::f64::consts::TAU * i as f64 / nb as f64;
            cos_t[i] = th.cos();
            sin_t[i] = th.sin();
        }
        let (mut m_end, mut plates) = ([0.0; MAX_SECTIONS], [0.0; MAX_SECTIONS]);
        for si in 0..s {
            plates[si] = if si + 1 == s { a.tip_plate_mass_kg } else { a.constraint_plate_mass_kg };
            m_end[si] = plates[si] + nb as f64 * a.bellows_mass_kg / scale;
        }
        let mut pulses = Vec::with_capacity(tip.pulses.len());
        for (k, p) in tip.pulses.iter().enumerate() {
            let (force, end) = vector_at_section(Quantity::PulseForce(k), &p.force_n, Quantity::PulseSection(k), p.section, s)?;
            if 2.0 * p.ramp_s > p.duration_s {
                return Err(PhysicsError::inconsistent(
                    &[Quantity::PulseRamp(k), Quantity::PulseDuration(k)],
                    format!("the ramps (2 × {} s) must fit in the duration ({} s)", p.ramp_s, p.duration_s),
                ));
            }
            pulses.push(Pulse { t0_s: p.t_s, duration_s: p.duration_s, ramp_s: p.ramp_s, peak_n: force, end });
        }
        let mut prev = 0.0;
        for (k, e) in payload.events.iter().enumerate() {
            if e.t_s < prev {
                return Err(PhysicsError::inconsistent(
                    &[Quantity::PayloadEventTime(k)],
                    format!("payload events must be in time order ({} after {prev})", e.t_s),
                ));
            }
            prev = e.t_s;
        }
        let points = Self::lumped_points(&m_end, &plates, s, a.plate_radius_m);
        let mut m = Self {
            body: Arc::new(ArmBody {
                s,
                nb,
                nq: 3 * s,
                n_chambers,
                radius,
                cos_t,
                sin_t,
                seg,
                m_end,
                points,
                plate_inertia: Self::ring_inertia(&points, s),
                hook: Hook {
                    offset: payload.offset_m,
                    length: payload.cable_length_m,
                    swing_damping_ratio: payload.swing_damping_ratio,
                    attach_s: payload.attach_s,
                },
                g: match a.mount {
                    Mount::Hanging => a.gravity_m_s2,
                    Mount::Upright => -a.gravity_m_s2,
                },
                creep_tau: [a.creep_fast_time_s, a.creep_slow_time_s],
                loss_tau: f64::INFINITY,
                drift_max: a.drift_softening,
                drift_travel: a.drift_travel_m / scale,
                drift_recovery: a.drift_recovery_s,
            }),
            payload0: payload.mass_kg,
            payload_events: payload.events.iter().map(|e| (e.t_s, e.mass_kg)).collect(),
            pulses,
            hand: hand::Hand::new(hand, s, substep_s, &m_end)?,
        };
        if a.loss_factor > 0.0 {
            m.tune_loss_branch(a.loss_factor);
        }
        m.check_weight(a)?;
        match integrator {
            Integrator::Heun => m.check_stability(substep_s)?,
            Integrator::Rosenbrock => m.check_resolution(substep_s)?,
        }
        Ok(m)
    }
}
