//! The generic sensor sampler every sensor uses: sample rate, delay, bias, Gaussian noise, quantisation.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

crate::param_enum! {
    /// Where a chamber's pressure sensor taps the line.
    pub enum SensorLocation {
        /// At the valve manifold, the upstream end of the tube (on the control board): it sees the
        /// valve's pulses at once and the chamber only through the line.
        Manifold = "manifold",
        /// In the chamber itself.
        Chamber = "chamber",
    }
}

crate::param_table! {
    /// A pressure sensor per chamber (read by the embedded controller and observed by the caller).
    pub struct PressureSensorParams {
        /// Where the sensor taps: `chamber` or `manifold` (the valve end of the tube). The paper does not say where its sensors sit; with them at the manifold this model chatters at every deadzone up to 3 kPa while the paper's rig holds at 2 kPa (docs/pneumatics.md), so the default taps the chamber until the rig is identified. With `tube.model = "delay"` both read the chamber.
        location: SensorLocation = SensorLocation::Chamber;
        /// Sample rate (the controller's 1 kHz loop, §4).
        rate_hz: f64 = 1000.0, range = [0.1, 100_000.0], unit = "Hz";
        /// Delay from sampling to the reading being available (ADC and filtering; the line's delay is in the tube model).
        delay_s: f64 = 0.0, range = [0.0, 1.0], unit = "s";
        /// Standard deviation of the Gaussian noise (not given by the paper; a board-level piezoresistive sensor's order of magnitude).
        noise_std_kpa: f64 = 0.3, range = [0.0, 100.0], unit = "kPa";
        /// Constant offset.
        bias_kpa: f64 = 0.0, range = [-100.0, 100.0], unit = "kPa";
        /// Quantisation step of the reading; 0 for none. The ExtenSA paper gives "a sensor precision of around 1 kPa" (§3.3.1); the ExtenSA rig ships 1, the generic default is 0.1 (docs/pneumatics.md, "Defaults").
        quantum_kpa: f64 = 0.1, range = [0.0, 100.0], unit = "kPa";
    }
}

/// A sampler in the sensor's own unit, with its delay line sized at construction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sampler {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Delay, s.
    pub delay_s: f64,
    /// Noise standard deviation.
    pub noise_std: f64,
    /// Bias.
    pub bias: f64,
    /// Quantum (0 = none).
    pub quantum: f64,
    /// Delay-line length in samples.
    pub capacity: usize,
}

/// A sampler's state: the ring of past readings and the index of the next sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SamplerState {
    /// Past readings, a ring indexed by sample number modulo its length.
    pub ring: Box<[f64]>,
    /// Number of samples taken so far (sample k is taken at t = k / rate).
    pub next_sample: u64,
}

impl SamplerState {
    /// Bytes this state owns on the heap (for up-front memory estimates).
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.ring)
    }
}

impl Sampler {
    /// A sampler; `scale` converts the parameter unit to the measured quantity's unit.
    pub fn new(rate_hz: f64, delay_s: f64, noise_std: f64, bias: f64, quantum: f64) -> Self {
        let capacity = (delay_s * rate_hz).ceil() as usize + 2;
        Self { rate_hz, delay_s, noise_std, bias, quantum, capacity }
    }

    /// The pressure sensor in Pa.
    pub fn pressure(p: &PressureSensorParams) -> Self {
        Self::new(p.rate_hz, p.delay_s, p.noise_std_kpa * 1e3, p.bias_kpa * 1e3, p.quantum_kpa * 1e3)
    }

    /// A state whose past readings all read `initial` (noise-free: the sensor has long settled).
    pub fn init(&self, initial: f64) -> SamplerState {
        SamplerState { ring: vec![self.quantise(initial + self.bias); self.capacity].into_boxed_slice(), next_sample: 0 }
    }

    #[inline]
    fn quantise(&self, x: f64) -> f64 {
        if self.quantum > 0.0 {
            // A step so fine that x/q overflows quantises nothing (found by the scenario fuzzer:
            // quantum_kpa = 1e-320 turned every reading into NaN).
            let k = round_half_away(x / self.quantum);
            if k.is_finite() {
                k * self.quantum
            } else {
                x
            }
        } else {
            x
        }
    }

    /// Takes every sample due at or before `t` from the true value `truth` (the value at the
    /// current substep end: sample instants resolve to the substep, documented in docs/pneumatics.md).
    #[inline]
    pub fn update<R: Rng + ?Sized>(&self, s: &mut SamplerState, t: f64, truth: f64, rng: &mut R) {
        let due = samples_by(t * self.rate_hz + 1e-9);
        while s.next_sample < due {
            let noise = if self.noise_std > 0.0 {
                let z: f64 = StandardNormal.sample(rng);
                self.noise_std * z
            } else {
                0.0
            };
            let k = (s.next_sample % self.capacity as u64) as usize;
            s.ring[k] = self.quantise(truth + self.bias + noise);
            s.next_sample += 1;
        }
    }

    /// Checks a restored sampler state against this sampler at time `t`: its ring has this
    /// sampler's length, and it has taken every sample due by `t` and none later (one fewer at
    /// reset, before the first substep). A ring or a count that no step could have left would
    /// index out of the ring or make the next step catch up on samples without end.
    pub fn check(&self, s: &SamplerState, t: f64) -> Result<(), String> {
        if s.ring.len() != self.capacity {
            return Err(format!("a sensor ring holds {} readings where this sensor keeps {}", s.ring.len(), self.capacity));
        }
        let due = samples_by(t * self.rate_hz + 1e-9);
        if s.next_sample > due || s.next_sample + 1 < due {
            return Err(format!("a sensor has taken {} samples at t = {t} s, where {due} are due", s.next_sample));
        }
        Ok(())
    }

    /// Whether a sample is due at or before `t` (so the caller can skip computing the truth).
    #[inline]
    pub fn due(&self, s: &SamplerState, t: f64) -> bool {
        s.next_sample < samples_by(t * self.rate_hz + 1e-9)
    }

    /// The reading available at time `t`: the newest sample taken at or before t − delay.
    #[inline]
    pub fn read(&self, s: &SamplerState, t: f64) -> f64 {
        let newest = s.next_sample as i64 - 1;
        let k = floor_i64((t - self.delay_s) * self.rate_hz + 1e-9).min(newest);
        let oldest = newest - self.capacity as i64 + 1;
        let k = k.max(oldest).max(0);
        if newest < 0 {
            return s.ring[0];
        }
        s.ring[(k as u64 % self.capacity as u64) as usize]
    }
}

/// ⌊x⌋ + 1 as a count (0 for x < 0 or NaN, saturating): the samples due by a time x sample
/// periods in. A float-to-integer conversion truncates and saturates, which for a count is
/// ⌊x⌋ (no libm `floor` call on the per-substep path).
#[inline(always)]
fn samples_by(x: f64) -> u64 {
    (x as u64).saturating_add(1)
}

/// ⌊x⌋ as an integer, exactly as `x.floor() as i64` (saturating; NaN gives 0), without a libm call.
#[inline(always)]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// `y.round()` (half away from zero, the sign of zero kept), exactly, without a libm call: below
/// 2⁵² in magnitude y − trunc(y) is exact, above it every float is an integer.
#[inline(always)]
fn round_half_away(y: f64) -> f64 {
    if y.is_nan() || y.abs() >= 4_503_599_627_370_496.0 {
        return y;
    }
    let t = (y as i64) as f64;
    let r = if (y - t).abs() >= 0.5 { t + 1f64.copysign(y) } else { t };
    r.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_helpers_are_libms_floor_and_round() {
        let mut xs = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994, -0.49999999999999994, 1e-300, -1e-300];
        xs.extend([
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370497.0,
            1e19,
            -1e19,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ]);
        let mut x = 1e-3;
        while x < 1e17 {
            xs.extend([x, -x, x * 1.37, -x * 1.37]);
            x *= 1.7;
        }
        for &x in &xs {
            assert_eq!(round_half_away(x).to_bits(), x.round().to_bits(), "round({x})");
            assert_eq!(floor_i64(x), x.floor() as i64, "floor({x})");
            assert_eq!(samples_by(x), (x.floor() as u64).saturating_add(1), "count({x})");
        }
    }
    use rand::SeedableRng;

    #[test]
    fn delay_and_rate_hold_the_reading() {
        let sm = Sampler::new(100.0, 0.05, 0.0, 0.0, 0.0);
        let mut s = sm.init(0.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        // A unit step at t = 0.1 s, stepped at 1 kHz.
        let mut first_seen = None;
        for n in 0..1000 {
            let t = n as f64 * 1e-3;
            let truth = if t >= 0.1 { 1.0 } else { 0.0 };
            sm.update(&mut s, t, truth, &mut rng);
            if first_seen.is_none() && sm.read(&s, t) > 0.5 {
                first_seen = Some(t);
            }
        }
        let t = first_seen.expect("step seen");
        assert!((t - 0.15).abs() < 1e-9, "step at 0.1 s seen at {t} s, expected 0.15 s");
    }

    #[test]
    fn subnormal_quantum_does_not_turn_readings_into_nan() {
        let sm = Sampler::new(1000.0, 0.0, 0.0, 0.0, 1e-320);
        let mut s = sm.init(101_325.0);
        sm.update(&mut s, 0.01, 150_000.0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
        assert_eq!(sm.read(&s, 0.01), 150_000.0);
    }

    #[test]
    fn noise_bias_and_quantum() {
        let sm = Sampler::new(1000.0, 0.0, 0.5, 2.0, 0.25);
        let mut s = sm.init(0.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut sum, mut sum2, n) = (0.0, 0.0, 20_000);
        for i in 0..n {
            let t = i as f64 * 1e-3;
            sm.update(&mut s, t, 10.0, &mut rng);
            let r = sm.read(&s, t);
            assert!(((r / 0.25).round() * 0.25 - r).abs() < 1e-12, "quantised");
            sum += r;
            sum2 += r * r;
        }
        let mean = sum / n as f64;
        let std = (sum2 / n as f64 - mean * mean).sqrt();
        assert!((mean - 12.0).abs() < 0.02, "mean {mean}");
        assert!((std - (0.25f64 + 0.25 * 0.25 / 12.0).sqrt()).abs() < 0.02, "std {std}");
    }
}

crate::param_table! {
    /// The IMU on the end plate: the tip's bending, sampled as u = α cos β and v = α sin β.
    pub struct ImuParams {
        /// Sample rate.
        rate_hz: f64 = 100.0, range = [0.1, 100_000.0], unit = "Hz";
        /// Delay of the reading.
        delay_s: f64 = 0.005, range = [0.0, 1.0], unit = "s";
        /// Noise standard deviation on each of u, v.
        noise_std_deg: f64 = 0.2, range = [0.0, 45.0], unit = "deg";
        /// Offset on each of u, v.
        bias_deg: f64 = 0.0, range = [-45.0, 45.0], unit = "deg";
        /// Quantisation step; 0 for none.
        quantum_deg: f64 = 0.01, range = [0.0, 10.0], unit = "deg";
    }
}

crate::param_table! {
    /// The wire (draw-wire) sensor along the central axis: the centreline length L.
    pub struct WireSensorParams {
        /// Sample rate.
        rate_hz: f64 = 100.0, range = [0.1, 100_000.0], unit = "Hz";
        /// Delay of the reading.
        delay_s: f64 = 0.005, range = [0.0, 1.0], unit = "s";
        /// Noise standard deviation.
        noise_std_mm: f64 = 0.3, range = [0.0, 100.0], unit = "mm";
        /// Offset.
        bias_mm: f64 = 0.0, range = [-100.0, 100.0], unit = "mm";
        /// Quantisation step; 0 for none.
        quantum_mm: f64 = 0.1, range = [0.0, 100.0], unit = "mm";
    }
}

crate::param_table! {
    /// The six-axis force sensor at the payload mount (ground truth for load estimators).
    pub struct ForceSensorParams {
        /// Sample rate.
        rate_hz: f64 = 1000.0, range = [0.1, 100_000.0], unit = "Hz";
        /// Delay of the reading.
        delay_s: f64 = 0.0, range = [0.0, 1.0], unit = "s";
        /// Noise standard deviation per axis.
        noise_std_n: f64 = 0.03, range = [0.0, 100.0], unit = "N";
        /// Offset per axis.
        bias_n: f64 = 0.0, range = [-100.0, 100.0], unit = "N";
        /// Quantisation step; 0 for none.
        quantum_n: f64 = 0.01, range = [0.0, 100.0], unit = "N";
    }
}

impl Sampler {
    /// The IMU in rad (on u and v).
    pub fn imu(p: &ImuParams) -> Self {
        let d = std::f64::consts::PI / 180.0;
        Self::new(p.rate_hz, p.delay_s, p.noise_std_deg * d, p.bias_deg * d, p.quantum_deg * d)
    }

    /// The wire sensor in m.
    pub fn wire(p: &WireSensorParams) -> Self {
        Self::new(p.rate_hz, p.delay_s, p.noise_std_mm * 1e-3, p.bias_mm * 1e-3, p.quantum_mm * 1e-3)
    }

    /// The force sensor in N.
    pub fn force(p: &ForceSensorParams) -> Self {
        Self::new(p.rate_hz, p.delay_s, p.noise_std_n, p.bias_n, p.quantum_n)
    }
}

crate::param_table! {
    /// A cable potentiometer along each chamber (BHA): the chamber's length.
    pub struct CableSensorParams {
        /// Sample rate.
        rate_hz: f64 = 50.0, range = [0.1, 100_000.0], unit = "Hz";
        /// Delay of the reading.
        delay_s: f64 = 0.04, range = [0.0, 1.0], unit = "s";
        /// Noise standard deviation.
        noise_std_mm: f64 = 0.5, range = [0.0, 100.0], unit = "mm";
        /// Offset.
        bias_mm: f64 = 0.0, range = [-100.0, 100.0], unit = "mm";
        /// Quantisation step; 0 for none.
        quantum_mm: f64 = 0.1, range = [0.0, 100.0], unit = "mm";
    }
}

impl Sampler {
    /// A cable potentiometer in m.
    pub fn cable(p: &CableSensorParams) -> Self {
        Self::new(p.rate_hz, p.delay_s, p.noise_std_mm * 1e-3, p.bias_mm * 1e-3, p.quantum_mm * 1e-3)
    }
}
