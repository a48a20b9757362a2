//! How the ExtenSA numbers move with the values still chosen to resemble a paper figure: each
//! at ×0.5 and ×1.5 of its default, with the paper model re-identified on each changed rig.

use super::extensa::identified;
use super::report::fmt_num;
use super::{pct, seed_of, Options, Plan, IDENTIFICATION_SEED};
use crate::parallel;
use anyhow::Result;
use softpneu::experiments::extensa as ex;
use softpneu::experiments::identify;
use softpneu::scenario::Rig;

/// The twin's values that are still chosen to resemble a paper figure (not from a datasheet):
/// (what, the fields scaled together, the figure they were fitted to).
pub(super) const STILL_FITTED: [(&str, &[&str], &str); 4] = [
    (
        "slip force, small element",
        &["arm.slip_force_small_n"],
        "Fig. 9B (ΔA ≈ 60 %, ΔE ≈ 20 % at 0.92 kg) and Fig. 7D (ΔA ≈ 8 % at 0.5 kg)",
    ),
    ("slip force, large element", &["arm.slip_force_large_n"], "the same"),
    ("payload offset below the end plate", &["payload.offset_m"], "Fig. 8A (α ≈ 60° → 56° under 0.92 kg)"),
    ("bellows stiffness in compression", &["arm.stiffness_compression_n_m"], "Fig. 8A (the plant's first calibration; no cited datasheet)"),
];

/// One run of the sensitivity study: the identification, the static loads and the sinusoids
/// of the plan on the rig with `extra` overrides.
pub(super) struct SensitivityRow {
    what: String,
    factor: f64,
    value: f64,
    k_n_m: f64,
    free_model_error_deg: f64,
    static_a_pct: f64,
    static_e_pct: f64,
    static_a2_pct: f64,
    static_e2_pct: f64,
    sinusoid_a_pct: [f64; 2],
}

/// The ExtenSA numbers at ×0.5 and ×1.5 of each [`STILL_FITTED`] value (and at the defaults),
/// each with its own identification of the paper model (what an experimenter would redo on a
/// changed rig). Runs in parallel: the identifications, then every variant's static-load run
/// and sinusoids as units of their own.
pub(super) fn sensitivity(opts: &Options, plan: &Plan) -> Result<Vec<SensitivityRow>> {
    let base = opts.extensa.scenario("extensa")?.params;
    let value_of = |field: &str| -> f64 {
        match field {
            "arm.slip_force_small_n" => base.arm.slip_force_small_n,
            "arm.slip_force_large_n" => base.arm.slip_force_large_n,
            "payload.offset_m" => base.payload.offset_m,
            "arm.stiffness_compression_n_m" => base.arm.stiffness_compression_n_m,
            _ => f64::NAN,
        }
    };
    let mut variants = vec![("defaults".to_string(), 1.0, f64::NAN, Vec::new())];
    for (what, fields, _) in STILL_FITTED {
        for f in [0.5, 1.5] {
            let ov: Vec<String> = fields.iter().map(|fld| format!("{fld}={}", f * value_of(fld))).collect();
            variants.push((what.to_string(), f, f * value_of(fields[0]), ov));
        }
    }
    let no = &softpneu::error::no_progress;
    let rigs: Vec<Rig> = variants.iter().map(|v| opts.extensa.with(v.3.iter().cloned())).collect();
    let ids =
        parallel::units(rigs.len(), |v| Ok(identify::paper_stiffness(&plan.identify, opts.seed + IDENTIFICATION_SEED, &rigs[v], no)?))?;
    let rigs: Vec<Rig> = ids.iter().zip(rigs).map(|(id, rig)| identified(&rig, id)).collect();
    // Per variant: the static loads, the 0.5 kg sinusoid, the 0.9 kg sinusoid.
    // The experiments' own seeds: the sinusoid's 0.5 kg run at its seed, the 0.9 kg one after it.
    let (static_seed, sinusoid_seed) = (opts.seed + seed_of("static-load"), opts.seed + seed_of("sinusoid"));
    let runs = parallel::grid(rigs.len(), 3, |v, k| {
        let ov = &rigs[v];
        Ok(match k {
            0 => ex::static_load(&plan.static_load, static_seed, ov, no)?,
            1 => ex::sinusoid(0.5, plan.sinusoid_period_s, 1, sinusoid_seed, ov, no)?,
            _ => ex::sinusoid(0.9, plan.sinusoid_period_s, 1, sinusoid_seed + 1, ov, no)?,
        })
    })?;
    let rows = variants.into_iter().zip(ids).zip(runs).map(|(((what, factor, value, _), id), runs)| {
        let st = &runs[0];
        let sin = |k: usize| pct(runs[k].results[0].delta_a_error());
        let (r0, r1) = (st.results[0], st.results.get(1).copied().unwrap_or(st.results[0]));
        SensitivityRow {
            what,
            factor,
            value,
            k_n_m: id.stiffness_n_m,
            free_model_error_deg: r0.alpha_free_deg - r0.model_free_deg,
            static_a_pct: pct(r0.delta_a_error()),
            static_e_pct: pct(r0.delta_e_error()),
            static_a2_pct: pct(r1.delta_a_error()),
            static_e2_pct: pct(r1.delta_e_error()),
            sinusoid_a_pct: [sin(1), sin(2)],
        }
    });
    Ok(rows.collect())
}

/// The sensitivity study as a Markdown table.
pub(super) fn sensitivity_markdown(rows: &[SensitivityRow]) -> String {
    let mut s = String::from("Each value at ×0.5 and ×1.5 of its default, the paper model re-identified on each changed rig. Fitted to: ");
    s += &STILL_FITTED
        .iter()
        .map(|(what, fields, fig)| format!("{what} (`{}`) to {fig}", fields.join("`, `")))
        .collect::<Vec<_>>()
        .join("; ");
    s += ".\n\n| value | × | set to | identified k (N/m) | free-state model error (°) | ΔA / ΔE error, 0.92 kg (calibrated-on, %) | \
          ΔA / ΔE error, 1.84 kg (held-out, %) | sinusoid ΔA error, 0.5 kg (calibrated-on) / 0.9 kg (held-out), % |\n|---|---:|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {:.0} | {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} |\n",
            r.what,
            r.factor,
            if r.value.is_finite() { fmt_num(r.value) } else { "—".into() },
            r.k_n_m,
            r.free_model_error_deg,
            r.static_a_pct,
            r.static_e_pct,
            r.static_a2_pct,
            r.static_e2_pct,
            r.sinusoid_a_pct[0],
            r.sinusoid_a_pct[1]
        );
    }
    s
}
