//! The papers' experiments as functions, the building blocks of `softpneu reproduce`: each runs
//! its simulations in the call (on the built-in scenarios, with dotted overrides on the rig) and
//! returns its headline numbers together with a [`Trace`] for the figures.
//!
//! - [`extensa`]: open-loop tracking (Fig. 6C), the sinusoid state-change estimation (Fig. 7)
//!   and the static loads with the direct, ΔA and ΔE estimators (Fig. 8–9).
//! - [`bha`]: the data collection, the cross-validation of Table II, the convergence times of
//!   Fig. 5, the threshold T from resting postures (§VI-A) and the interaction of Fig. 8.
//!
//! Every function is deterministic in its seed. Long runs report progress through a
//! [`crate::error::Progress`] callback (the number of control periods simulated since the last call, at least
//! every [`REPORT_EVERY`] of them), which may be called from several threads; an `Err` from it
//! (Ctrl-C: [`Error::Interrupted`](crate::Error::Interrupted)) stops the run and is returned.

pub mod bha;
pub mod deadzone;
pub mod extensa;
pub mod identify;

use crate::error::Result;
pub use crate::protocol::Trace;
pub use crate::scenario::Rig;
use crate::sim::Model;

pub use crate::protocol::REPORT_EVERY;
pub(crate) use crate::protocol::{report, report_rest};

/// The shipped scenario `name` on `rig`, as a model.
pub(crate) fn builtin(name: &str, rig: &Rig) -> Result<Model> {
    Model::new(rig.scenario(name)?)
}

/// Root mean square of a sequence (NaN for an empty one).
pub(crate) fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v * v;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

pub use crate::paper_models::mean_std;
