//! The BHA paper's data-collection protocol (§V-A): per segment a grid of pressures, a wait at
//! each point for the mechanical equilibrium, the cable lengths recorded; repeated in several
//! traversal orders. The samples are what the inverse equilibrium models are fitted to.

use super::{report, report_rest, Trace};
use crate::error::{ArgumentError, Error, Progress, Result};
use crate::sim::{step, Action, Model};
use std::sync::Arc;

/// One recorded equilibrium sample of one segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Trial number.
    pub trial: usize,
    /// Position in the trial's traversal.
    pub order: usize,
    /// Segment (0-based).
    pub segment: usize,
    /// Commanded pressures, mbar.
    pub pressure_mbar: [f64; 3],
    /// Pressures measured by the valves' sensors, mbar.
    pub pressure_meas_mbar: [f64; 3],
    /// Cable-potentiometer lengths, m.
    pub length_m: [f64; 3],
}

/// A collection as a table: one row per sample (trial, order, segment 1-based, commanded and
/// measured pressures in mbar, cable lengths in m).
pub fn samples_trace(samples: &[Sample]) -> Trace {
    let columns = [
        "trial",
        "order",
        "segment",
        "p1_mbar",
        "p2_mbar",
        "p3_mbar",
        "p1_meas_mbar",
        "p2_meas_mbar",
        "p3_meas_mbar",
        "l1_m",
        "l2_m",
        "l3_m",
    ];
    let rows = samples
        .iter()
        .map(|s| {
            let mut r = vec![s.trial as f64, s.order as f64, (s.segment + 1) as f64];
            r.extend_from_slice(&s.pressure_mbar);
            r.extend_from_slice(&s.pressure_meas_mbar);
            r.extend_from_slice(&s.length_m);
            r
        })
        .collect();
    Trace { columns: columns.iter().map(|c| c.to_string()).collect(), rows, valves: None }
}

/// The grid point of each step of trial `trial` (indices into the per-axis levels), in order.
pub fn traversal(points: usize, trial: usize, seed: u64) -> Vec<[usize; 3]> {
    let mut grid: Vec<[usize; 3]> = (0..points.pow(3)).map(|k| [k / (points * points), (k / points) % points, k % points]).collect();
    match trial {
        0 => {}
        1 => grid.reverse(),
        _ => {
            use rand::seq::SliceRandom;
            let mut rng = crate::sim::env_rng(seed, 1000 + trial as u64);
            grid.shuffle(&mut rng);
        }
    }
    grid
}

/// Runs the collection protocol from a reset with `seed`; every segment of three chambers is
/// driven through its own grid simultaneously. Reports the control periods done to `progress`
/// (an `Err` from it stops the collection and is returned). [`collection_steps`] is the total.
pub fn collect(model: Arc<Model>, seed: u64, progress: Progress) -> Result<Vec<Sample>> {
    let p = &model.scenario.params;
    let c = &p.collect;
    let n = model.chambers();
    let segments = n / 3;
    let dt = model.control_period_s();
    let wait = (c.wait_s / dt).round().max(1.0) as usize;
    let mut state = model.reset(seed, 0)?;
    let mut samples = Vec::with_capacity(c.trials * c.points_per_axis.pow(3) * segments);
    let mut sp = vec![0.0; n];
    let mut done = 0;
    for trial in 0..c.trials {
        for (order, pt) in traversal(c.points_per_axis, trial, seed).into_iter().enumerate() {
            for i in 0..n {
                let (lo, hi) = p.setpoint_range_of(i);
                let level = pt[i % 3] as f64 / (c.points_per_axis - 1) as f64;
                sp[i] = lo.max(0.0) + (hi - lo.max(0.0)) * level;
            }
            let mut out = model.observe(&state);
            for _ in 0..wait {
                out = step(&model, &mut state, &Action::Pressure(&sp))?;
                done += 1;
                report(done, progress)?;
            }
            let arm = out.arm.ok_or_else(|| Error::Argument(ArgumentError::invalid("collect", "model", "data collection needs an arm")))?;
            for s in 0..segments {
                let k = 3 * s;
                samples.push(Sample {
                    trial,
                    order,
                    segment: s,
                    pressure_mbar: [sp[k] * 10.0, sp[k + 1] * 10.0, sp[k + 2] * 10.0],
                    pressure_meas_mbar: [
                        out.pressure_meas_kpa[k] * 10.0,
                        out.pressure_meas_kpa[k + 1] * 10.0,
                        out.pressure_meas_kpa[k + 2] * 10.0,
                    ],
                    length_m: [arm.cable_meas_m[k], arm.cable_meas_m[k + 1], arm.cable_meas_m[k + 2]],
                });
            }
        }
    }
    report_rest(done, progress)?;
    Ok(samples)
}

/// Control periods of the collection protocol of `model` (its progress total).
pub fn collection_steps(model: &Model) -> u64 {
    let c = &model.scenario.params.collect;
    let wait = (c.wait_s / model.control_period_s()).round().max(1.0) as u64;
    c.trials as u64 * (c.points_per_axis as u64).pow(3) * wait
}
