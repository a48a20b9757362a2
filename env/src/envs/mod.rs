//! Layer 7, the environments: one env ([`Env`]), the batched env ([`BatchEnv`]) and the
//! registry of named envs ([`registry`]), all thin layers over `sim::step` and a `task::Task`.

mod batch;
pub mod registry;
mod single;

pub use batch::{BatchEnv, BatchSnapshot, Threads, MAX_THREADS};
pub use registry::{EnvSpec, ENVS};
pub use single::{Env, EnvSnapshot};
