//! Logs to fit against: the columns of the traces `softpneu run` writes (`time_s`, the commanded
//! inputs, the measured signals), read from CSV or taken from a [`Trace`], checked against the
//! model they are to be replayed through.

use crate::error::{LogError, Result};
use crate::physics::pneumatics::controller::ActionMode;
use crate::protocol::{Trace, ValveLog};
use crate::sim::Model;
use std::path::Path;

/// Largest log file read (bytes): a log is a table of numbers, not a stream.
pub const MAX_LOG_BYTES: u64 = 1 << 30;

/// A measured signal that a log can carry and the replay can compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// Chamber `i`'s pressure sensor, gauge kPa (column `pressure_meas_<i>_kpa`).
    Pressure(usize),
    /// The IMU's u = α cos β, deg (from columns `imu_alpha_deg` and `imu_beta_deg`).
    ImuU,
    /// The IMU's v = α sin β, deg (from the same two columns).
    ImuV,
    /// The wire sensor's length, m (column `wire_length_m`; the ExtenSA's).
    Wire,
    /// Chamber `i`'s cable potentiometer, m (column `cable_meas_<i>_m`; the BHA's).
    Cable(usize),
    /// The force sensor's reading along base axis `k` (x, y, z), N (column
    /// `force_meas_<x|y|z>_n`; the ExtenSA's, at the mount).
    Force(usize),
}

pub use crate::sim::FORCE_AXES;

impl Signal {
    /// The signal's name in results (and in `weights`).
    pub fn name(&self) -> String {
        match self {
            Signal::Pressure(i) => format!("pressure_meas_{i}_kpa"),
            Signal::ImuU => "imu_u_deg".into(),
            Signal::ImuV => "imu_v_deg".into(),
            Signal::Wire => "wire_length_m".into(),
            Signal::Cable(i) => format!("cable_meas_{i}_m"),
            Signal::Force(k) => format!("force_meas_{}_n", FORCE_AXES[*k]),
        }
    }

    /// The signal's unit.
    pub fn unit(&self) -> &'static str {
        match self {
            Signal::Pressure(_) => "kPa",
            Signal::ImuU | Signal::ImuV => "deg",
            Signal::Wire | Signal::Cable(_) => "m",
            Signal::Force(_) => "N",
        }
    }

    /// The signal's value in a model's output (the replay's reading).
    pub fn of(&self, out: &crate::sim::StepOutput) -> f64 {
        match self {
            Signal::Pressure(i) => out.pressure_meas_kpa[*i],
            Signal::ImuU => out.arm.map_or(f64::NAN, |a| a.imu_alpha_rad.to_degrees() * a.imu_beta_rad.cos()),
            Signal::ImuV => out.arm.map_or(f64::NAN, |a| a.imu_alpha_rad.to_degrees() * a.imu_beta_rad.sin()),
            Signal::Wire => out.arm.map_or(f64::NAN, |a| a.wire_length_m),
            Signal::Cable(i) => out.arm.map_or(f64::NAN, |a| a.cable_meas_m[*i]),
            Signal::Force(k) => out.arm.map_or(f64::NAN, |a| a.force_meas_n[*k]),
        }
    }

    /// The quantisation step of this signal's sensor, in its unit (the IMU's per angle).
    pub fn quantum(&self, model: &Model) -> f64 {
        let p = &model.scenario.params;
        match self {
            Signal::Pressure(_) => p.pressure_sensor.quantum_kpa,
            Signal::ImuU | Signal::ImuV => p.imu.quantum_deg,
            Signal::Wire => p.wire_sensor.quantum_mm * 1e-3,
            Signal::Cable(_) => p.cable_sensor.quantum_mm * 1e-3,
            Signal::Force(_) => p.force_sensor.quantum_n,
        }
    }

    /// The sample rate of the sensor behind this signal, Hz.
    pub fn rate_hz(&self, model: &Model) -> f64 {
        let p = &model.scenario.params;
        match self {
            Signal::Pressure(_) => p.pressure_sensor.rate_hz,
            Signal::ImuU | Signal::ImuV => p.imu.rate_hz,
            Signal::Wire => p.wire_sensor.rate_hz,
            Signal::Cable(_) => p.cable_sensor.rate_hz,
            Signal::Force(_) => p.force_sensor.rate_hz,
        }
    }

    /// Rows of a log between two readings that are certainly different samples of this
    /// signal's sensor: ⌈row rate / sensor rate⌉, at least 1 (a 50 Hz sensor in a 100 Hz log
    /// holds each sample for two rows, so its noise repeats at lag 1).
    pub fn independent_lag(&self, model: &Model) -> usize {
        let rows_per_s = 1.0 / model.control_period_s();
        ((rows_per_s / self.rate_hz(model)) - 1e-9).ceil().max(1.0) as usize
    }

    /// The scenario's noise standard deviation of this signal, in its unit (the default
    /// weight is its inverse), and the field that sets it.
    pub fn noise(&self, model: &Model) -> (f64, &'static str) {
        let p = &model.scenario.params;
        match self {
            Signal::Pressure(_) => (p.pressure_sensor.noise_std_kpa, "pressure_sensor.noise_std_kpa"),
            Signal::ImuU | Signal::ImuV => (p.imu.noise_std_deg, "imu.noise_std_deg"),
            Signal::Wire => (p.wire_sensor.noise_std_mm * 1e-3, "wire_sensor.noise_std_mm"),
            Signal::Cable(_) => (p.cable_sensor.noise_std_mm * 1e-3, "cable_sensor.noise_std_mm"),
            Signal::Force(_) => (p.force_sensor.noise_std_n, "force_sensor.noise_std_n"),
        }
    }
}

/// The columns a model's log has for its commanded inputs, in action order (the names
/// `softpneu run` writes: `pressure_setpoint_<i>_kpa` or the valve duties).
pub fn input_columns(model: &Model) -> Vec<String> {
    model.action_space().column_names()
}

/// One experiment's log, checked against a model: the commanded input of every control period
/// and the measured signals after it.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Where it came from (a path, or a label for an in-memory trace).
    pub file: String,
    /// `time_s` of each row: the end of control period `k + 1` (row 1 is one period after the start).
    pub time_s: Vec<f64>,
    /// The commanded input of each row (applied during the period that ends at its time).
    pub inputs: Vec<Vec<f64>>,
    /// The measured signals, each with its values per row.
    pub signals: Vec<(Signal, Vec<f64>)>,
    /// The action interface of the inputs.
    pub mode: ActionMode,
    /// The rig's latched valve commands (its valve log: every on-off valve's on-time per PWM
    /// period, period-major), when the log carries them; the replay then latches these
    /// instead of what its controller would (docs/fitting.md, "The valve log").
    pub valves: Option<std::sync::Arc<[f64]>>,
}

/// A table of named columns (a CSV file's or a trace's) before it is checked.
struct Table<'a> {
    file: &'a str,
    columns: &'a [String],
    rows: &'a [Vec<f64>],
    /// Each row's number in the file (rows count from 1 after the header, blank lines
    /// included, so row r is line r + 1); `None`: the rows in order.
    numbers: Option<&'a [usize]>,
}

impl Table<'_> {
    /// The file's row number of data row `k`.
    fn row(&self, k: usize) -> usize {
        self.numbers.map_or(k + 1, |n| n[k])
    }

    fn missing(&self, column: &str, reason: &str) -> LogError {
        LogError::MissingColumn { file: self.file.into(), column: column.into(), reason: reason.into(), found: self.columns.join(", ") }
    }

    fn index(&self, column: &str, reason: &str) -> std::result::Result<usize, LogError> {
        self.columns.iter().position(|c| c == column).ok_or_else(|| self.missing(column, reason))
    }

    /// The column's values, every one finite.
    fn column(&self, column: &str, reason: &str) -> std::result::Result<Vec<f64>, LogError> {
        let k = self.index(column, reason)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(r, row)| {
                let x = row[k];
                if x.is_finite() {
                    Ok(x)
                } else {
                    Err(LogError::BadValue {
                        file: self.file.into(),
                        column: column.into(),
                        row: self.row(r),
                        reason: format!("{x} is not a finite number"),
                    })
                }
            })
            .collect()
    }
}

impl Log {
    /// A log from a trace in memory (`protocol::run`'s, with its valve log if it recorded
    /// one), labelled `file` in errors.
    pub fn from_trace(file: &str, trace: &Trace, model: &Model, wanted: Option<&[String]>) -> Result<Self> {
        let mut log = Self::check(Table { file, columns: &trace.columns, rows: &trace.rows, numbers: None }, model, wanted)?;
        if let Some(v) = &trace.valves {
            let columns = ValveLog::columns(model.chambers());
            let rows: Vec<Vec<f64>> = v
                .on_times
                .chunks(v.valves.max(1))
                .enumerate()
                .map(|(j, on)| [j as f64, j as f64 * v.period_s].into_iter().chain(on.iter().copied()).collect())
                .collect();
            log.valves = Some(check_valves(Table { file, columns: &columns, rows: &rows, numbers: None }, model, &log)?);
        }
        Ok(log)
    }

    /// Reads a CSV log (a header of column names, then one row of numbers per control period;
    /// `NaN` cells are allowed in columns the replay does not use).
    pub fn read_csv(path: &Path, model: &Model, wanted: Option<&[String]>) -> Result<Self> {
        let file = path.display().to_string();
        let (columns, rows, numbers) = read_table(path)?;
        Self::check(Table { file: &file, columns: &columns, rows: &rows, numbers: Some(&numbers) }, model, wanted)
    }

    /// Reads the valve log beside a log read from `path` (`<stem>.valves.csv`), if there is
    /// one, and checks it against the model and the log.
    fn read_valves_beside(mut self, path: &Path, model: &Model) -> Result<Self> {
        let vpath = ValveLog::path_beside(path);
        if vpath.exists() {
            let file = vpath.display().to_string();
            let (columns, rows, numbers) = read_table(&vpath)?;
            self.valves = Some(check_valves(Table { file: &file, columns: &columns, rows: &rows, numbers: Some(&numbers) }, model, &self)?);
        }
        Ok(self)
    }
}

/// A CSV table as read: its header's names, its rows of numbers, and each row's number in the
/// file (blank lines are skipped but counted).
type CsvTable = (Vec<String>, Vec<Vec<f64>>, Vec<usize>);

/// Reads a CSV table ([`CsvTable`]).
fn read_table(path: &Path) -> Result<CsvTable> {
    let file = path.display().to_string();
    let read = |reason: String| LogError::Read { file: file.clone(), reason };
    let meta = std::fs::metadata(path).map_err(|e| read(format!("cannot read log: {e}")))?;
    if !meta.is_file() {
        return Err(read("not a regular file (a log is a CSV file)".into()).into());
    }
    if meta.len() > MAX_LOG_BYTES {
        return Err(read(format!("{} bytes exceeds the limit of {MAX_LOG_BYTES} bytes", meta.len())).into());
    }
    let text = std::fs::read_to_string(path).map_err(|e| read(format!("cannot read log: {e}")))?;
    let mut lines = text.lines();
    let header = lines.next().filter(|h| !h.trim().is_empty()).ok_or_else(|| read("empty file: no header row".into()))?;
    let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let mut rows = Vec::new();
    let mut numbers = Vec::new();
    for (r, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != columns.len() {
            return Err(LogError::BadValue {
                file: file.clone(),
                column: columns.last().cloned().unwrap_or_default(),
                row: r + 1,
                reason: format!("{} cells, the header has {} columns", cells.len(), columns.len()),
            }
            .into());
        }
        let mut row = Vec::with_capacity(cells.len());
        for (c, cell) in cells.iter().enumerate() {
            let cell = cell.trim();
            let x = cell.parse::<f64>().map_err(|_| LogError::BadValue {
                file: file.clone(),
                column: columns[c].clone(),
                row: r + 1,
                reason: format!("\"{cell}\" is not a number"),
            })?;
            row.push(x);
        }
        rows.push(row);
        numbers.push(r + 1);
    }
    Ok((columns, rows, numbers))
}

/// Checks a valve log against the model and its trace's log: the columns
/// [`ValveLog::columns`], period j in row j starting at j T (T the model's PWM period), every
/// on-time finite in [0, T], and every period the log's duration latches present. Returns the
/// on-times, period-major.
fn check_valves(t: Table, model: &Model, log: &Log) -> Result<std::sync::Arc<[f64]>> {
    let file = t.file.to_string();
    let pm = &model.plant.pneu;
    let refuse = |reason: String| -> crate::Error { LogError::Read { file: file.clone(), reason }.into() };
    if pm.kind != crate::physics::pneumatics::valve::ValveKind::OnOff || log.mode != ActionMode::Pressure {
        return Err(refuse(
            "a valve log replays an on-off embedded controller's commands: the scenario must have on-off valves in pressure mode".into(),
        ));
    }
    let expected = ValveLog::columns(model.chambers());
    if t.columns != expected.as_slice() {
        return Err(refuse(format!("the header is {}, a valve log's is {}", t.columns.join(","), expected.join(","))));
    }
    let period = pm.timing.period_s;
    let nv = 2 * model.chambers();
    let mut on = Vec::with_capacity(t.rows.len() * nv);
    for (r, row) in t.rows.iter().enumerate() {
        let bad = |column: &str, reason: String| -> crate::Error {
            LogError::BadValue { file: file.clone(), column: column.into(), row: t.row(r), reason }.into()
        };
        if row[0] != r as f64 {
            return Err(bad("period", format!("period {} where {r} is next (one row per PWM period, from 0)", row[0])));
        }
        let start = r as f64 * period;
        let off = (row[1] - start).abs();
        if off.is_nan() || off > 1e-9 * start.max(1.0) {
            return Err(bad("time_s", format!("{} s is not period {r}'s start {start} s (the PWM period is {period} s)", row[1])));
        }
        for (k, &x) in row[2..].iter().enumerate() {
            if !(x.is_finite() && (0.0..=period * (1.0 + 1e-12)).contains(&x)) {
                return Err(bad(&expected[k + 2], format!("on-time {x} s is not in [0, {period}] s (the PWM period)")));
            }
            on.push(x);
        }
    }
    // Period j latches at j T, so a log of duration D latches every j with j T < D.
    let duration = log.time_s.last().copied().unwrap_or(0.0);
    let needed = (0..).take_while(|&j| (j as f64) * period < duration).count();
    if t.rows.len() < needed {
        return Err(refuse(format!(
            "{} PWM periods logged, the log's {duration} s latch {needed} (one row per period of {period} s)",
            t.rows.len()
        )));
    }
    Ok(on.into())
}

impl Log {
    /// Reads an NPZ log: one 1-D float64 array per column (`time_s.npy`, …), all of one length,
    /// as numpy's `np.savez(path, time_s=…, …)` writes them (stored; `np.savez_compressed`'s
    /// deflated entries are refused as unreadable).
    pub fn read_npz(path: &Path, model: &Model, wanted: Option<&[String]>) -> Result<Self> {
        use std::io::Read;
        let file = path.display().to_string();
        let read = |reason: String| LogError::Read { file: file.clone(), reason };
        let meta = std::fs::metadata(path).map_err(|e| read(format!("cannot read log: {e}")))?;
        if !meta.is_file() || meta.len() > MAX_LOG_BYTES {
            return Err(read(format!("not a regular file of at most {MAX_LOG_BYTES} bytes")).into());
        }
        let f = std::fs::File::open(path).map_err(|e| read(format!("cannot read log: {e}")))?;
        let mut zip = zip::ZipArchive::new(f).map_err(|e| read(format!("not an NPZ (zip) archive: {e}")))?;
        let mut columns = Vec::new();
        let mut data: Vec<Vec<f64>> = Vec::new();
        for k in 0..zip.len() {
            let entry = zip.by_index(k).map_err(|e| read(format!("entry {k}: {e}")))?;
            let Some(name) = entry.name().strip_suffix(".npy").map(str::to_string) else { continue };
            let mut bytes = Vec::new();
            entry.take(MAX_LOG_BYTES).read_to_end(&mut bytes).map_err(|e| read(format!("{name}.npy: {e}")))?;
            let values =
                parse_npy(&bytes).map_err(|reason| LogError::BadValue { file: file.clone(), column: name.clone(), row: 0, reason })?;
            if let Some(first) = data.first() {
                if values.len() != first.len() {
                    return Err(LogError::BadValue {
                        file,
                        column: name,
                        row: 0,
                        reason: format!("{} values, `{}` has {}", values.len(), columns[0], first.len()),
                    }
                    .into());
                }
            }
            columns.push(name);
            data.push(values);
        }
        let n = data.first().map_or(0, Vec::len);
        let rows: Vec<Vec<f64>> = (0..n).map(|r| data.iter().map(|c| c[r]).collect()).collect();
        Self::check(Table { file: &file, columns: &columns, rows: &rows, numbers: None }, model, wanted)
    }

    /// Reads a log by its extension: `.npz` as NPZ, anything else as CSV.
    pub fn read(path: &Path, model: &Model, wanted: Option<&[String]>) -> Result<Self> {
        let log = if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npz")) {
            Self::read_npz(path, model, wanted)?
        } else {
            Self::read_csv(path, model, wanted)?
        };
        log.read_valves_beside(path, model)
    }

    fn check(t: Table, model: &Model, wanted: Option<&[String]>) -> Result<Self> {
        let file = t.file.to_string();
        if t.rows.is_empty() {
            return Err(LogError::Read { file, reason: "no data rows".into() }.into());
        }
        // A column named twice would be read from its first occurrence only, silently.
        for (k, c) in t.columns.iter().enumerate() {
            if let Some(j) = t.columns[..k].iter().position(|d| d == c) {
                let reason = format!("column `{c}` appears twice (columns {} and {}); which one to replay is ambiguous", j + 1, k + 1);
                return Err(LogError::Read { file, reason }.into());
            }
        }
        let dt = model.control_period_s();
        let time_s = t.column("time_s", "the time of each row")?;
        let tol = 2e-6 + 1e-6 * dt;
        for (r, &x) in time_s.iter().enumerate() {
            let (prev, expected) = if r == 0 { (0.0, dt) } else { (time_s[r - 1], time_s[r - 1] + dt) };
            if (x - expected).abs() > tol {
                let reason = if r == 0 {
                    format!("first time {x} s is not one control period ({dt} s, `sim.control_period_s`) after the start: the replay starts from rest at t = 0")
                } else if x <= prev {
                    format!("time {x} s does not increase (previous row {prev} s)")
                } else {
                    format!("step {} s from the previous row is not the control period {dt} s (`sim.control_period_s`)", x - prev)
                };
                return Err(LogError::Time { file, row: t.row(r), reason }.into());
            }
        }
        let names = input_columns(model);
        let mut cols = Vec::with_capacity(names.len());
        for name in &names {
            cols.push(t.column(name, "a commanded input of the model's action space")?);
        }
        let inputs: Vec<Vec<f64>> = (0..t.rows.len()).map(|r| cols.iter().map(|c| c[r]).collect()).collect();
        for (r, input) in inputs.iter().enumerate() {
            let action = match model.action_mode() {
                ActionMode::Pressure => crate::sim::Action::Pressure(input),
                ActionMode::Valve => crate::sim::Action::Valve(input),
            };
            if let Err(e) = model.validate_action(&action) {
                let column = match &e {
                    crate::Error::Action(crate::error::ActionError::OutOfRange { index, .. }) => names[*index].clone(),
                    _ => names[0].clone(),
                };
                return Err(LogError::BadValue { file, column, row: t.row(r), reason: e.to_string() }.into());
            }
        }
        let mut available: Vec<Signal> = (0..model.chambers()).map(Signal::Pressure).collect();
        // Each robot's own sensors: the ExtenSA's IMU, wire and force sensor, the BHA's cables.
        match (model.plant.arm().is_some(), model.scenario.params.scenario.robot) {
            (true, crate::scenario::Robot::Bha) => available.extend((0..model.chambers()).map(Signal::Cable)),
            (true, _) => {
                available.extend([Signal::ImuU, Signal::ImuV, Signal::Wire]);
                available.extend((0..3).map(Signal::Force));
            }
            (false, _) => {}
        }
        let source = |s: &Signal| -> Vec<String> {
            match s {
                Signal::Pressure(_) | Signal::Cable(_) | Signal::Force(_) => vec![s.name()],
                Signal::ImuU | Signal::ImuV => vec!["imu_alpha_deg".into(), "imu_beta_deg".into()],
                Signal::Wire => vec!["wire_length_m".into()],
            }
        };
        let chosen: Vec<Signal> = match wanted {
            Some(names) => {
                let mut v = Vec::new();
                for n in names {
                    let s = available.iter().find(|s| s.name() == *n).ok_or_else(|| crate::error::ArgumentError::UnknownChoice {
                        function: "fit".into(),
                        argument: "signals".into(),
                        value: n.clone(),
                        allowed: available.iter().map(Signal::name).collect::<Vec<_>>().join(", "),
                    })?;
                    v.push(*s);
                }
                v
            }
            None => available.iter().filter(|s| source(s).iter().all(|c| t.columns.contains(c))).copied().collect(),
        };
        if chosen.is_empty() {
            return Err(t
                .missing(
                    &available.first().map(Signal::name).unwrap_or_default(),
                    &format!(
                        "no measured signal: a log needs one of {}",
                        available.iter().map(Signal::name).collect::<Vec<_>>().join(", ")
                    ),
                )
                .into());
        }
        let mut signals = Vec::with_capacity(chosen.len());
        for s in chosen {
            let values = match s {
                Signal::Pressure(_) => t.column(&s.name(), "a measured pressure")?,
                Signal::Wire => t.column("wire_length_m", "the wire sensor's reading")?,
                Signal::Cable(_) => t.column(&s.name(), "a cable potentiometer's reading")?,
                Signal::Force(_) => t.column(&s.name(), "the force sensor's reading")?,
                Signal::ImuU | Signal::ImuV => {
                    let a = t.column("imu_alpha_deg", "the IMU's bending angle")?;
                    let b = t.column("imu_beta_deg", "the IMU's bending direction")?;
                    a.iter()
                        .zip(&b)
                        .map(|(a, b)| if s == Signal::ImuU { a * b.to_radians().cos() } else { a * b.to_radians().sin() })
                        .collect()
                }
            };
            signals.push((s, values));
        }
        Ok(Self { file, time_s, inputs, signals, mode: model.action_mode(), valves: None })
    }

    /// A row's commanded `input` as the action of the log's interface.
    pub fn action<'b>(&self, input: &'b [f64]) -> crate::sim::Action<'b> {
        match self.mode {
            ActionMode::Pressure => crate::sim::Action::Pressure(input),
            ActionMode::Valve => crate::sim::Action::Valve(input),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Whether the log has no rows (never, once checked).
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// The values of a 1-D little-endian float64 `.npy` (version 1 to 3, C order).
fn parse_npy(b: &[u8]) -> std::result::Result<Vec<f64>, String> {
    if b.len() < 10 || &b[..6] != b"\x93NUMPY" {
        return Err("not a .npy array".into());
    }
    let (len, start) = match b[6] {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10),
        2 | 3 if b.len() >= 12 => (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12),
        v => return Err(format!(".npy version {v} is not supported")),
    };
    let header = b.get(start..start + len).and_then(|h| std::str::from_utf8(h).ok()).ok_or("truncated .npy header")?;
    let compact: String = header.chars().filter(|c| !c.is_whitespace()).collect();
    if !compact.contains("'descr':'<f8'") {
        return Err(format!("dtype is not little-endian float64 ('<f8'): {}", header.trim()));
    }
    if !compact.contains("'fortran_order':False") {
        return Err("Fortran-ordered arrays are not supported".into());
    }
    let shape = compact.split("'shape':(").nth(1).and_then(|r| r.split(')').next()).ok_or("no shape in the .npy header")?;
    let dims: Vec<&str> = shape.split(',').filter(|d| !d.is_empty()).collect();
    let n: usize = match dims.as_slice() {
        [d] => d.parse().map_err(|_| format!("bad shape ({shape})"))?,
        _ => return Err(format!("shape ({shape}) is not one column (1-D)")),
    };
    let body = &b[start + len..];
    if body.len() != 8 * n {
        return Err(format!("{} data bytes for {n} values", body.len()));
    }
    Ok(body.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
}
