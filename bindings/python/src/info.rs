//! The Rust step [`Info`] as Python dicts (one env) and dicts of arrays (a batch), and the
//! spaces as tuples: one table of keys for both.

use crate::errors;
use numpy::ndarray::{ArrayD, ArrayView, IxDyn};
use numpy::{IntoPyArray, ToPyArray};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyString};
use softpneu::physics::pneumatics::MAX_CHAMBERS;
use softpneu::scenario::Robot;
use softpneu::task::{BoxSpace, Info};

/// (low, high, names, units) of a space.
pub type Bounds = (Vec<f64>, Vec<f64>, Vec<String>, Vec<String>);

/// A space as the tuple the Python classes build `gymnasium.spaces.Box` from.
pub fn bounds(s: BoxSpace) -> Bounds {
    (s.low, s.high, s.names, s.units)
}

/// How a scalar `info` value is read.
type Getter = fn(&Info) -> f64;

type Field = (&'static str, Getter);

/// The scalar `info` keys of a robot and how to read them.
fn scalar_fields(robot: Robot) -> Vec<Field> {
    let mut f: Vec<Field> = vec![("time_s", |i| i.time_s)];
    match robot {
        Robot::Bha => f.extend([
            ("push_force_n", (|i: &Info| i.push_force_n) as fn(&Info) -> f64),
            ("hand_force_n", |i| i.hand_force_n),
            ("hand_work_j", |i| i.hand_work_j),
            ("reward_length", |i| i.reward_length),
            ("reward_time", |i| i.reward_time),
            ("reward_interaction", |i| i.reward_interaction),
            ("push_power_w", |i| i.push_power_w),
            ("reward_hold", |i| i.reward_hold),
        ]),
        Robot::Extensa => f.extend([
            ("alpha_deg", (|i: &Info| i.alpha_deg) as fn(&Info) -> f64),
            ("beta_deg", |i| i.beta_deg),
            ("length_m", |i| i.length_m),
            ("payload_kg", |i| i.payload_kg),
            ("tip_force_n", |i| i.tip_force_n),
            ("push_force_n", |i| i.push_force_n),
            ("hand_force_n", |i| i.hand_force_n),
            ("hand_work_j", |i| i.hand_work_j),
            ("target_alpha_deg", |i| i.target_alpha_deg),
            ("target_beta_deg", |i| i.target_beta_deg),
            ("target_length_m", |i| i.target_length_m),
            ("reward_angle", |i| i.reward_angle),
            ("reward_length", |i| i.reward_length),
            ("reward_estimate", |i| i.reward_estimate),
            ("mass_estimate_kg", |i| i.mass_estimate_kg),
        ]),
        Robot::Bench => {}
    }
    f.extend([("reward_air", (|i: &Info| i.reward_air) as fn(&Info) -> f64), ("air_used_g", |i| i.air_used_g)]);
    f
}

/// An `info` array: (key, getter, scale, shape after the env axis); the getter's first
/// `shape.product()` values are the array's.
type ArrayField = (&'static str, ArrayGetter, f64, Vec<usize>);

/// How an `info` array's values are read.
type ArrayGetter = fn(&Info) -> &[f64];

/// The `info` arrays of a robot with `n` chambers: per chamber, and the 3-vectors.
fn array_fields(robot: Robot, n: usize) -> Vec<ArrayField> {
    match robot {
        Robot::Bha => vec![
            ("chamber_length_m", |i| &i.chamber_length_m, 1.0, vec![n / 3, 3]),
            ("target_chamber_length_m", |i| &i.target_chamber_length_m, 1.0, vec![n / 3, 3]),
            ("pressure_mbar", |i| &i.pressure_kpa, 10.0, vec![n / 3, 3]),
        ],
        Robot::Extensa => vec![
            ("pressure_kpa", |i| &i.pressure_kpa, 1.0, vec![n]),
            ("hook_position_m", |i| &i.hook_position_m, 1.0, vec![3]),
            ("payload_position_m", |i| &i.payload_position_m, 1.0, vec![3]),
        ],
        Robot::Bench => vec![("pressure_kpa", |i| &i.pressure_kpa, 1.0, vec![n])],
    }
}

/// An n-d array of `shape` from `values` (an internal error if they disagree: a bug).
fn array<'py, T: numpy::Element>(py: Python<'py>, shape: Vec<usize>, values: Vec<T>) -> PyResult<Bound<'py, PyAny>> {
    let a = ArrayD::from_shape_vec(shape, values).map_err(|e| errors::internal(py, format!("info array: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

/// One env's `info` built the fast way, for the per-step path: the key table is looked up once
/// (at construction) with its keys as interned Python strings, every array is scaled on the stack
/// and copied once into its NumPy array, nothing else is allocated. Its keys and shapes are those of
/// [`batch_info`] without the env axis and the masks.
pub struct InfoWriter {
    robot: Robot,
    scalars: Vec<(Py<PyString>, Getter)>,
    arrays: Vec<(Py<PyString>, ArrayGetter, f64, Vec<usize>)>,
    converged: Py<PyString>,
    is_success: Py<PyString>,
    valve_switches: Py<PyString>,
}

impl InfoWriter {
    /// The writer of a robot's infos with `n_chambers` chambers.
    pub fn new(py: Python<'_>, robot: Robot, n_chambers: usize) -> Self {
        let key = |k: &str| PyString::intern(py, k).unbind();
        Self {
            robot,
            scalars: scalar_fields(robot).into_iter().map(|(k, get)| (key(k), get)).collect(),
            arrays: array_fields(robot, n_chambers).into_iter().map(|(k, get, scale, shape)| (key(k), get, scale, shape)).collect(),
            converged: key("converged"),
            is_success: key("is_success"),
            valve_switches: key("valve_switches"),
        }
    }

    /// The `info` dict of `info`.
    pub fn write<'py>(&self, py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, get) in &self.scalars {
            d.set_item(k.bind(py), PyFloat::new(py, get(info)))?;
        }
        let mut buf = [0.0; MAX_CHAMBERS];
        for (k, get, scale, shape) in &self.arrays {
            let (src, out) = (get(info), &mut buf[..shape.iter().product()]);
            if src.len() < out.len() {
                return Err(errors::internal(py, format!("info array {k}: {} values for {}", src.len(), out.len())));
            }
            for (o, x) in out.iter_mut().zip(src) {
                *o = x * scale;
            }
            let view = ArrayView::from_shape(IxDyn(shape), out).map_err(|e| errors::internal(py, format!("info array {k}: {e}")))?;
            d.set_item(k.bind(py), view.to_pyarray(py))?;
        }
        if self.robot == Robot::Bha {
            d.set_item(self.converged.bind(py), info.converged)?;
        }
        if self.robot != Robot::Bench {
            d.set_item(self.is_success.bind(py), info.is_success)?;
        }
        d.set_item(self.valve_switches.bind(py), info.valve_switches)?;
        Ok(d)
    }
}

/// Batched infos: a dict of arrays (leading axis = env), with gymnasium's `_key` masks, built
/// straight from the Rust infos.
pub fn batch_info<'py>(py: Python<'py>, robot: Robot, infos: &[Info]) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let m = infos.len();
    let Some(first) = infos.first() else { return Ok(out) };
    let n = first.n_chambers;
    let mask = vec![true; m].into_pyarray(py);
    let put = |k: &str, v: Bound<'py, PyAny>| -> PyResult<()> {
        out.set_item(k, v)?;
        out.set_item(format!("_{k}"), mask.clone())
    };
    for (k, get) in scalar_fields(robot) {
        put(k, infos.iter().map(get).collect::<Vec<f64>>().into_pyarray(py).into_any())?;
    }
    for (k, get, scale, shape) in array_fields(robot, n) {
        let len: usize = shape.iter().product();
        let mut v = Vec::with_capacity(m * len);
        for i in infos {
            v.extend(get(i)[..len].iter().map(|x| x * scale));
        }
        let mut full = vec![m];
        full.extend(shape);
        put(k, array(py, full, v)?)?;
    }
    if robot == Robot::Bha {
        put("converged", infos.iter().map(|i| i.converged).collect::<Vec<bool>>().into_pyarray(py).into_any())?;
    }
    if robot != Robot::Bench {
        put("is_success", infos.iter().map(|i| i.is_success).collect::<Vec<bool>>().into_pyarray(py).into_any())?;
    }
    put("valve_switches", infos.iter().map(|i| i.valve_switches).collect::<Vec<u64>>().into_pyarray(py).into_any())?;
    Ok(out)
}

/// A (rows, cols) array from row-major `values` (an internal error if they disagree: a bug).
pub fn matrix<'py, T: numpy::Element>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    values: Vec<T>,
) -> PyResult<Bound<'py, numpy::PyArray2<T>>> {
    numpy::ndarray::Array2::from_shape_vec((rows, cols), values)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| errors::internal(py, format!("array of shape ({rows}, {cols}): {e}")))
}
