//! Layer 8, the protocols: scripted runs of a scenario (`softpneu run`'s programs, or a task
//! scenario under the paper's feed-forward controller) and the BHA data collection, each
//! recorded as a [`Trace`] or as samples.

pub mod collect;
pub mod program;

pub use collect::{collect, collection_steps, samples_trace, traversal, Sample};
pub use program::{action_at, driver_for, duration_s, run, run_observed, Driver};

use crate::error::{Progress, Result};

/// A run's trace: named columns, one row per control period.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Column names with units.
    pub columns: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<f64>>,
    /// The on-off valves' latched on-times, when the run recorded them (a program run in
    /// pressure mode: what the embedded controller commanded, `<name>.valves.csv`).
    pub valves: Option<ValveLog>,
}

/// The valve commands a closed-loop run latched: every on-off valve's on-time in every PWM
/// period, the log a rig's embedded controller can keep of its own commands (docs/fitting.md,
/// "The valve log").
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ValveLog {
    /// The PWM period T, s: period j starts at j T.
    pub period_s: f64,
    /// Valves per period: the inlet of chamber i at 2i, its outlet at 2i + 1.
    pub valves: usize,
    /// On-times, s, period-major: period j's valve k at `j · valves + k`.
    pub on_times: Vec<f64>,
}

impl ValveLog {
    /// The log's column names for `chambers` chambers: `period`, `time_s`, then
    /// `inlet_on_s_<i>`, `outlet_on_s_<i>` for each chamber.
    pub fn columns(chambers: usize) -> Vec<String> {
        let mut c = vec!["period".to_string(), "time_s".to_string()];
        for i in 0..chambers {
            c.push(format!("inlet_on_s_{i}"));
            c.push(format!("outlet_on_s_{i}"));
        }
        c
    }

    /// Periods logged.
    pub fn periods(&self) -> usize {
        self.on_times.len() / self.valves.max(1)
    }

    /// The file beside a trace `path` that holds its valve log: `<stem>.valves.csv`.
    pub fn path_beside(path: &std::path::Path) -> std::path::PathBuf {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        path.with_file_name(format!("{stem}.valves.csv"))
    }
}

impl Trace {
    /// The values of a column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Control periods between two progress reports of a long run.
pub const REPORT_EVERY: usize = 100;

/// Reports to `progress` after every [`REPORT_EVERY`]-th control period `k` (1-based).
pub(crate) fn report(k: usize, progress: Progress) -> Result<()> {
    if k.is_multiple_of(REPORT_EVERY) {
        progress(REPORT_EVERY as u64)?;
    }
    Ok(())
}

/// Reports the periods of a run of `steps` that [`report`] has not.
pub(crate) fn report_rest(steps: usize, progress: Progress) -> Result<()> {
    progress((steps % REPORT_EVERY) as u64)
}
