//! Layer 2, the physics components: each built from its own parameter struct, each with tests
//! against its physical law, none aware of scenarios, tasks or policies.
//!
//! - [`pneumatics`]: sources, valves, tubes, chambers and the embedded pressure controller.
//! - [`mechanics`]: constant-curvature section chains driven by bellows (ExtenSA, BHA).
//! - [`sensor`]: the generic sampler (rate, delay, noise, bias, quantisation) every sensor uses.
//! - [`quantity`]: what a construction check refuses, named by physical quantity
//!   ([`PhysicsError`]); the scenario layer names the fields.

pub mod mechanics;
pub mod pneumatics;
pub mod quantity;
pub mod sensor;

pub use quantity::{PhysicsError, Quantity};
