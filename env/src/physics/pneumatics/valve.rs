//! Valves: 2/2 on-off solenoid valves driven by PWM, and proportional pressure regulators.

use super::flow::Iso6358;
use crate::lanes::{clamp, Real};
use serde::{Deserialize, Serialize};

crate::param_enum! {
    /// The valve type that feeds each chamber.
    pub enum ValveKind {
        /// An inlet and an outlet 2/2 on-off valve per chamber, PWM-driven (ExtenSA).
        OnOff = "on_off",
        /// One proportional pressure regulator per chamber, exhausting to atmosphere (BHA).
        Proportional = "proportional",
    }
}

crate::param_table! {
    /// A 2/2 on-off solenoid valve (ExtenSA rig: SX12F at up to 350 Hz), one per inlet and outlet.
    pub struct OnOffValveParams {
        /// ISO 6358 sonic conductance C of the open valve. Small 2/2 solenoid valves: 0.25–0.5.
        sonic_conductance_dm3_s_bar: f64 = 0.3, range = [1e-4, 100.0], unit = "dm³/(s·bar)";
        /// ISO 6358 critical pressure ratio b. Small 2/2 solenoid valves: 0.25–0.38.
        critical_ratio: f64 = 0.3, range = [0.0, 0.9];
        /// ISO 6358 sonic conductance of the outlet (exhaust) valve; the rig uses the same SX12F model for both, hence the same default.
        outlet_sonic_conductance_dm3_s_bar: f64 = 0.3, range = [1e-4, 100.0], unit = "dm³/(s·bar)";
        /// ISO 6358 critical pressure ratio of the outlet valve.
        outlet_critical_ratio: f64 = 0.3, range = [0.0, 0.9];
        /// Pressure ratio above which the flow is linearised so that it goes to zero with a finite slope.
        linear_ratio: f64 = 0.999, range = [0.9, 0.99999];
        /// Dead time from a commanded opening to the valve being open.
        open_delay_s: f64 = 0.0015, range = [0.0, 0.05], unit = "s";
        /// Dead time from a commanded closing to the valve being shut.
        close_delay_s: f64 = 0.001, range = [0.0, 0.05], unit = "s";
        /// Maximum switching frequency; the PWM period is its inverse, so no valve switches faster.
        max_switching_hz: f64 = 350.0, range = [1.0, 5000.0], unit = "Hz";
        /// Shortest pulse the driver emits: shorter on-times are dropped and shorter off-times filled (the effective duty's deadzone).
        min_pulse_s: f64 = 0.0003, range = [0.0, 0.1], unit = "s";
        /// Reverse pressure across a shut poppet valve at which it lifts off its seat and relieves (opening fully 5 kPa later).
        reverse_crack_kpa: f64 = 2.0, range = [0.0, 100.0], unit = "kPa";
    }
}

crate::param_table! {
    /// A proportional pressure-regulator valve (the BHA's), one per chamber, exhausting to atmosphere.
    pub struct ProportionalValveParams {
        /// ISO 6358 sonic conductance of the fully open spool (supply side and exhaust side).
        sonic_conductance_dm3_s_bar: f64 = 0.5, range = [1e-4, 100.0], unit = "dm³/(s·bar)";
        /// ISO 6358 critical pressure ratio b.
        critical_ratio: f64 = 0.3, range = [0.0, 0.9];
        /// Pressure ratio above which the flow is linearised.
        linear_ratio: f64 = 0.999, range = [0.9, 0.99999];
        /// Time constant of the first-order lag between the commanded and the regulated setpoint.
        lag_s: f64 = 0.05, range = [0.0, 10.0], unit = "s";
        /// Pressure error at which the spool is fully open; below it the opening is proportional.
        full_open_error_kpa: f64 = 5.0, range = [0.01, 100.0], unit = "kPa";
    }
}

/// PWM and dead-time timing of an on-off valve, as seen at the chamber (tube delay included).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PwmTiming {
    /// PWM period, s.
    pub period_s: f64,
    /// Minimum pulse (and minimum gap), s.
    pub min_pulse_s: f64,
    /// Delay from a commanded rising edge to flow at the chamber, s.
    pub on_delay_s: f64,
    /// Delay from a commanded falling edge to no flow at the chamber, s.
    pub off_delay_s: f64,
    /// Number of past PWM periods a valve must remember.
    pub history_len: usize,
}

impl PwmTiming {
    /// Timing for a PWM period, minimum pulse, dead times and an extra transport delay;
    /// `window_s` is the longest interval [`PwmTiming::open_time`] will be asked about (the substep).
    pub fn new(period_s: f64, min_pulse_s: f64, open_delay_s: f64, close_delay_s: f64, transport_delay_s: f64, window_s: f64) -> Self {
        let on_delay_s = open_delay_s + transport_delay_s;
        let off_delay_s = close_delay_s + transport_delay_s;
        // A period j can still be open at j·T + T + off_delay; keep every period that can reach
        // back into the current window.
        let history_len = ((off_delay_s.max(on_delay_s) + window_s) / period_s).ceil() as usize + 3;
        Self { period_s, min_pulse_s, on_delay_s, off_delay_s, history_len }
    }

    /// Commanded on-time within one period for a duty in [0, 1], after the minimum-pulse rule:
    /// on-times below the minimum pulse are dropped, off-times below it are filled.
    #[inline]
    pub fn on_time(&self, duty: f64) -> f64 {
        let on = duty.clamp(0.0, 1.0) * self.period_s;
        if on < self.min_pulse_s {
            0.0
        } else if self.period_s - on < self.min_pulse_s {
            self.period_s
        } else {
            on
        }
    }

    /// Time during [t0, t1] that the valve passes flow at the chamber, given its history.
    /// Each period j contributes the interval [jT + on_delay, jT + on_j + off_delay]; overlapping
    /// intervals (back-to-back pulses) merge, so a valve held at duty 1 stays open.
    pub fn open_time(&self, h: &ValveHistory, t0: f64, t1: f64) -> f64 {
        let mut total = 0.0;
        self.open_intervals(h, t0, |s, e| total += overlap(s, e, t0, t1));
        total
    }

    /// Calls `f(start, end)` for each merged open interval of the history, in time order, that
    /// can reach `t0` or later. Nothing when the valve has been shut long enough (most valves,
    /// most of the time, inside the controller's deadzone: its last pulse ended before `t0`).
    #[inline]
    fn open_intervals(&self, h: &ValveHistory, t0: f64, mut f: impl FnMut(f64, f64)) {
        if h.last_period < 0 || h.last_open < 0 || (h.last_open + 1) as f64 * self.period_s + self.off_delay_s <= t0 {
            return;
        }
        let n = self.history_len as i64;
        let first = (h.last_period - n + 1).max(0);
        let mut cur: Option<(f64, f64)> = None;
        let mut prev_full = false;
        // The ring index of period j, advanced with j (one division per call, not per period).
        let mut slot = (first % n) as usize;
        for j in first..=h.last_period {
            let on = h.on_times[slot];
            slot = if slot + 1 == n as usize { 0 } else { slot + 1 };
            // A command held high across the period boundary has no edge there.
            let continues = prev_full;
            prev_full = on >= self.period_s;
            if on <= 0.0 {
                continue;
            }
            let start = j as f64 * self.period_s + self.on_delay_s;
            let end = j as f64 * self.period_s + on + self.off_delay_s;
            if end <= start {
                continue; // a pulse shorter than the valve's net dead time never opens it
            }
            cur = match cur {
                Some((s, e)) if start <= e || continues => Some((s, e.max(end))),
                Some((s, e)) => {
                    f(s, e);
                    Some((start, end))
                }
                None => Some((start, end)),
            };
        }
        if let Some((s, e)) = cur {
            f(s, e);
        }
    }

    /// The valve's open intervals that overlap [t0, t1], computed once for a window that is
    /// then asked about in parts ([`OpenWindow::open_time`]).
    #[inline]
    pub fn window(&self, h: &ValveHistory, t0: f64, t1: f64) -> OpenWindow {
        let mut w = OpenWindow::SHUT;
        self.open_intervals(h, t0, |s, e| {
            if e > t0 && s < t1 {
                if w.count < MAX_SPANS {
                    w.spans[w.count] = (s, e);
                }
                w.count += 1;
            }
        });
        w
    }
}

/// Most open intervals an [`OpenWindow`] holds (a substep of up to three PWM periods).
const MAX_SPANS: usize = 4;

/// A valve's open intervals within one window (a substep), found once from its history.
#[derive(Debug, Clone, Copy)]
pub struct OpenWindow {
    count: usize,
    spans: [(f64, f64); MAX_SPANS],
}

impl OpenWindow {
    /// A valve that stays shut through the window.
    pub const SHUT: Self = OpenWindow { count: 0, spans: [(0.0, 0.0); MAX_SPANS] };

    /// Time during [ta, tb], a part of the window, that the valve passes flow; `None` when the
    /// window holds more intervals than it keeps (then ask [`PwmTiming::open_time`]). The same
    /// bits as [`PwmTiming::open_time`]: the intervals left out overlap nothing of the window
    /// and would add +0.
    #[inline]
    pub fn open_time(&self, ta: f64, tb: f64) -> Option<f64> {
        if self.count > MAX_SPANS {
            return None;
        }
        let mut total = 0.0;
        for &(s, e) in &self.spans[..self.count] {
            total += overlap(s, e, ta, tb);
        }
        Some(total)
    }

    /// The window's open intervals, or `None` when it holds more than it keeps.
    #[inline]
    pub fn spans(&self) -> Option<&[(f64, f64)]> {
        (self.count <= MAX_SPANS).then(|| &self.spans[..self.count])
    }
}

/// Most open intervals [`OpenWindow::spans`] returns.
pub const WINDOW_SPANS: usize = MAX_SPANS;

/// [`OpenWindow::open_time`] of windows of a pack of plants, one per lane, the open intervals
/// padded with empty ones at 0 (each overlaps nothing of a window after t = 0 and adds +0).
#[inline(always)]
pub fn open_time_lanes<R: Real>(spans: &[(R, R); MAX_SPANS], count: usize, ta: R, tb: R) -> R {
    let mut total = R::splat(0.0);
    for &(s, e) in &spans[..count] {
        total = total + overlap(s, e, ta, tb);
    }
    total
}

#[inline(always)]
fn overlap<R: Real>(a0: R, a1: R, b0: R, b1: R) -> R {
    (a1.min(b1) - a0.max(b0)).max(R::splat(0.0))
}

/// The dynamic state of one on-off valve: its duty register, the on-times latched in the last
/// periods, and its switching count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValveHistory {
    /// Duty written by the controller (or the caller), latched at the next period start.
    pub duty_register: f64,
    /// Index of the newest latched period (−1: none yet).
    pub last_period: i64,
    /// Latched on-times, a ring indexed by period number modulo its length, s.
    pub on_times: Box<[f64]>,
    /// Commanded rising edges so far.
    pub switches: u64,
    /// Newest period with a non-zero on-time (−1: none).
    pub last_open: i64,
}

impl ValveHistory {
    /// Bytes this history owns on the heap (for up-front memory estimates).
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.on_times)
    }
}

impl ValveHistory {
    /// A closed valve with room for `timing.history_len` periods.
    pub fn new(timing: &PwmTiming) -> Self {
        Self { duty_register: 0.0, last_period: -1, on_times: vec![0.0; timing.history_len].into_boxed_slice(), switches: 0, last_open: -1 }
    }

    /// Latches the duty register into period `j` (called at t = jT); returns the on-time.
    pub fn latch(&mut self, timing: &PwmTiming, j: i64) -> f64 {
        let on = timing.on_time(self.duty_register);
        self.latch_on(timing, on, j);
        on
    }

    /// Latches the on-time `on` (s, in [0, T]) into period `j`, whatever the duty register
    /// holds (a replay of a rig's logged valve commands, [`ValveScript::Replay`]).
    pub fn latch_on(&mut self, timing: &PwmTiming, on: f64, j: i64) {
        let n = self.on_times.len() as i64;
        let prev_on = if self.last_period == j - 1 && j > 0 { self.on_times[((j - 1) % n) as usize] } else { 0.0 };
        if on > 0.0 && prev_on < timing.period_s {
            self.switches += 1;
        }
        // Periods skipped (none in normal stepping) are closed.
        for k in (self.last_period + 1).max(j - n + 1)..j {
            self.on_times[(k % n) as usize] = 0.0;
        }
        self.on_times[(j % n) as usize] = on;
        self.last_period = j;
        if on > 0.0 {
            self.last_open = j;
        }
    }
}

/// The on-off valves' latched on-times, period by period: recorded as a run latches them, or
/// replayed in place of what the controller's duties would latch (a fit of a closed-loop log
/// that carries the rig's valve commands, docs/fitting.md). Not part of the physical state: a
/// state carries one only while it records or replays, and it is not serialised.
#[derive(Debug, Clone, PartialEq)]
pub enum ValveScript {
    /// Each latched period appends every valve's on-time (s), in valve order (inlet of chamber
    /// i at 2i, outlet at 2i + 1).
    Record(Vec<f64>),
    /// Period j latches `on_times[j · valves + k]` into valve k; a period past the end latches
    /// every valve shut.
    Replay(std::sync::Arc<[f64]>),
}

/// A proportional valve's flow characteristics and lag.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProportionalValve {
    /// Flow of the fully open spool (valve in series with the tube).
    pub flow: Iso6358,
    /// Lag time constant, s.
    pub lag_s: f64,
    /// Error for full opening, Pa.
    pub full_open_error_pa: f64,
}

impl ProportionalValve {
    /// Spool opening in [−1, 1] for a regulated setpoint and the valve's outlet pressure:
    /// positive connects supply → chamber, negative chamber → exhaust.
    #[inline(always)]
    pub fn opening<R: Real>(&self, p_reg: R, p_out: R) -> R {
        clamp((p_reg - p_out) / R::splat(self.full_open_error_pa), -1.0, 1.0)
    }

    /// Exact first-order lag update over `h` seconds: the factor 1 − exp(−h/τ).
    pub fn lag_factor(&self, h: f64) -> f64 {
        if self.lag_s <= 0.0 {
            1.0
        } else {
            1.0 - (-h / self.lag_s).exp()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing() -> PwmTiming {
        PwmTiming::new(1.0 / 350.0, 0.0003, 0.0015, 0.001, 0.0, 0.01)
    }

    #[test]
    fn min_pulse_drops_and_fills() {
        let t = timing();
        assert_eq!(t.on_time(0.05), 0.0);
        assert_eq!(t.on_time(0.97), t.period_s);
        assert!((t.on_time(0.5) - 0.5 * t.period_s).abs() < 1e-15);
    }

    /// Total open time over 100 periods at 50 % duty, integrated with a coarse and a fine
    /// window, equals the analytic sum of the shifted pulses: no error from substep rounding.
    #[test]
    fn open_time_is_exact_for_any_substep() {
        let t = timing();
        let horizon = 100.0 * t.period_s;
        let integrate = |dt: f64| {
            let mut h = ValveHistory::new(&t);
            h.duty_register = 0.5;
            let (mut t0, mut j, mut total) = (0.0_f64, 0_i64, 0.0);
            let steps = (horizon / dt).round() as usize;
            for n in 0..steps {
                let t1 = (n + 1) as f64 * dt;
                while (j as f64) * t.period_s < t1 {
                    h.latch(&t, j);
                    j += 1;
                }
                total += t.open_time(&h, t0, t1);
                t0 = t1;
            }
            total
        };
        // Each pulse opens 1.5 ms after its period start and closes 1.0 ms after 0.5 T.
        let expect = 100.0 * (0.5 * t.period_s - 0.0005);
        for dt in [horizon / 571.0, horizon / 20_000.0] {
            let got = integrate(dt);
            assert!((got - expect).abs() < 1e-12, "dt {dt}: open {got} s, expected {expect} s");
        }
    }

    #[test]
    fn duty_one_stays_open() {
        let t = timing();
        let mut h = ValveHistory::new(&t);
        h.duty_register = 1.0;
        let t0 = 5.0 * t.period_s;
        // Latch every period that has started by the end of the window, as stepping does.
        for j in 0..=((t0 + 0.01) / t.period_s) as i64 {
            h.latch(&t, j);
        }
        assert!((t.open_time(&h, t0, t0 + 0.01) - 0.01).abs() < 1e-12);
        assert_eq!(h.switches, 1, "back-to-back full pulses are one opening");
    }

    #[test]
    fn short_pulse_below_net_dead_time_never_opens() {
        let t = PwmTiming::new(1.0 / 350.0, 0.0, 0.002, 0.0005, 0.0, 0.01);
        let mut h = ValveHistory::new(&t);
        h.duty_register = 0.4; // 1.14 ms < 2 − 0.5 ms
        h.latch(&t, 0);
        assert_eq!(t.open_time(&h, 0.0, 0.01), 0.0);
    }

    /// The intervals found once per window give every part of the window the bits that
    /// `open_time` gives it, over random duties, dead times and window splits.
    #[test]
    fn a_window_gives_the_bits_of_open_time_in_every_part() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut uniform = || rng.random::<f64>();
        let mut open = 0;
        for case in 0..200 {
            let h = 0.0005 * (1.0 + 3.0 * uniform());
            let t = PwmTiming::new(1.0 / 350.0, 0.0003, 0.004 * uniform(), 0.004 * uniform(), 0.006 * uniform(), h);
            let mut v = ValveHistory::new(&t);
            let mut j = 0i64;
            for step in 0..400 {
                let (t0, t1) = (step as f64 * h, (step + 1) as f64 * h);
                if step % 7 == 0 {
                    v.duty_register = if uniform() < 0.3 { 0.0 } else { uniform() * 1.2 };
                }
                while (j as f64) * t.period_s < t1 {
                    v.latch(&t, j);
                    j += 1;
                }
                let w = t.window(&v, t0, t1);
                let k = 1 + case % 4;
                for part in 0..k {
                    let ta = t0 + part as f64 * (h / k as f64);
                    let tb = if part + 1 == k { t1 } else { t0 + (part + 1) as f64 * (h / k as f64) };
                    let direct = t.open_time(&v, ta, tb);
                    open += usize::from(direct > 0.0);
                    if let Some(got) = w.open_time(ta, tb) {
                        assert_eq!(got.to_bits(), direct.to_bits(), "case {case}, step {step}, part {part}");
                    }
                }
            }
        }
        assert!(open > 1000, "valves were open in {open} parts");
    }
}
