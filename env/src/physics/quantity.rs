//! What a component's construction checks refuse, in the physics' own terms: the quantities a
//! refusal depends on (a tube's length, the substep, a plate's mass, the time of the k-th payload
//! event), never the scenario fields that set them. The scenario layer maps each [`Quantity`]
//! to its field path and the file that set it (`scenario::physics_error`).

use super::pneumatics::source::PumpKind;

/// A physical quantity (or a model choice) a construction check depends on. Indexed variants
/// name an entry of a schedule (the k-th payload event, pulse or hand move, from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantity {
    /// The pneumatic substep.
    Substep,
    /// The mechanics' step under the linearly implicit integrator.
    MechanicsSubstep,
    /// The mechanics' integrator (explicit Heun or linearly implicit).
    MechanicsIntegrator,
    /// The control period.
    ControlPeriod,
    /// The number of chambers.
    ChamberCount,
    /// A chamber's dead volume (ports, end caps).
    DeadVolume,
    /// The initial chamber pressure.
    InitialPressure,
    /// The on-off valves' sonic conductance.
    ValveConductance,
    /// The tube's length.
    TubeLength,
    /// The tube's inner diameter.
    TubeInnerDiameter,
    /// The segmented line's segment count.
    TubeSegments,
    /// The valve block's (manifold's) internal volume.
    ManifoldVolume,
    /// Where the pressure sensors sit (chamber or manifold).
    SensorLocation,
    /// A pump-fed source's reservoir volume.
    ReservoirVolume(PumpKind),
    /// The number of sections.
    Sections,
    /// The bellows per section.
    BellowsPerSection,
    /// Whether a chamber spans all sections or its own.
    ChamberSpan,
    /// The bellows' shortest length.
    MinLength,
    /// The bellows' free length.
    FreeLength,
    /// The bellows' longest length.
    MaxLength,
    /// The bellows' pitch radius, per section.
    RadiusPerSection,
    /// The bellows' effective-area scale, per section.
    AreaScalePerSection,
    /// A bellows' mass.
    BellowsMass,
    /// The tip plate's mass.
    TipPlateMass,
    /// A constraint plate's mass.
    ConstraintPlateMass,
    /// The payload's mass.
    PayloadMass,
    /// Gravity.
    Gravity,
    /// The bellows' stiffness in compression.
    StiffnessCompression,
    /// The bellows' stiffness in extension.
    StiffnessExtension,
    /// The stiffness of the bellows' hard limits.
    LimitStiffness,
    /// The bellows' damping.
    Damping,
    /// The time of the k-th payload event.
    PayloadEventTime(usize),
    /// The peak force of the k-th tip-force pulse.
    PulseForce(usize),
    /// The section end the k-th tip-force pulse acts at.
    PulseSection(usize),
    /// The ramp time of the k-th tip-force pulse.
    PulseRamp(usize),
    /// The duration of the k-th tip-force pulse.
    PulseDuration(usize),
    /// The start time of the k-th hand move.
    HandMoveTime(usize),
    /// The displacement of the k-th hand move.
    HandMoveDisplacement(usize),
    /// The section end the k-th hand move grips.
    HandMoveSection(usize),
    /// The hand's grip stiffness.
    HandStiffness,
    /// The hand's grip damping.
    HandDamping,
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use Quantity::*;
        match *self {
            Substep => write!(f, "substep"),
            MechanicsSubstep => write!(f, "mechanics step"),
            MechanicsIntegrator => write!(f, "mechanics integrator"),
            ControlPeriod => write!(f, "control period"),
            ChamberCount => write!(f, "chamber count"),
            DeadVolume => write!(f, "chamber dead volume"),
            InitialPressure => write!(f, "initial chamber pressure"),
            ValveConductance => write!(f, "valve sonic conductance"),
            TubeLength => write!(f, "tube length"),
            TubeInnerDiameter => write!(f, "tube inner diameter"),
            TubeSegments => write!(f, "line segments"),
            ManifoldVolume => write!(f, "manifold volume"),
            SensorLocation => write!(f, "pressure sensor location"),
            ReservoirVolume(PumpKind::Supply) => write!(f, "supply reservoir volume"),
            ReservoirVolume(PumpKind::Vacuum) => write!(f, "vacuum reservoir volume"),
            Sections => write!(f, "sections"),
            BellowsPerSection => write!(f, "bellows per section"),
            ChamberSpan => write!(f, "chamber span"),
            MinLength => write!(f, "bellows minimum length"),
            FreeLength => write!(f, "bellows free length"),
            MaxLength => write!(f, "bellows maximum length"),
            RadiusPerSection => write!(f, "pitch radius per section"),
            AreaScalePerSection => write!(f, "area scale per section"),
            BellowsMass => write!(f, "bellows mass"),
            TipPlateMass => write!(f, "tip plate mass"),
            ConstraintPlateMass => write!(f, "constraint plate mass"),
            PayloadMass => write!(f, "payload mass"),
            Gravity => write!(f, "gravity"),
            StiffnessCompression => write!(f, "compression stiffness"),
            StiffnessExtension => write!(f, "extension stiffness"),
            LimitStiffness => write!(f, "hard-limit stiffness"),
            Damping => write!(f, "bellows damping"),
            PayloadEventTime(k) => write!(f, "time of payload event {k}"),
            PulseForce(k) => write!(f, "force of tip pulse {k}"),
            PulseSection(k) => write!(f, "section of tip pulse {k}"),
            PulseRamp(k) => write!(f, "ramp of tip pulse {k}"),
            PulseDuration(k) => write!(f, "duration of tip pulse {k}"),
            HandMoveTime(k) => write!(f, "start of hand move {k}"),
            HandMoveDisplacement(k) => write!(f, "displacement of hand move {k}"),
            HandMoveSection(k) => write!(f, "section of hand move {k}"),
            HandStiffness => write!(f, "grip stiffness"),
            HandDamping => write!(f, "grip damping"),
        }
    }
}

/// A component that cannot be built from its parameters, in physics terms. The scenario layer
/// turns it into a [`crate::error::ScenarioError`] naming the fields.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PhysicsError {
    /// Quantities each in range that together make the model impossible or unstable; the first
    /// is the one to change.
    #[error("inconsistent {}: {message}", list(.quantities))]
    Inconsistent {
        /// What the refusal depends on, the one to change first.
        quantities: Vec<Quantity>,
        /// Why, with the values.
        message: String,
    },
    /// A quantity outside the range the rest of the model allows it.
    #[error("{quantity} = {value} outside {min}..={max} {unit}")]
    OutOfRange {
        /// The quantity.
        quantity: Quantity,
        /// Its value.
        value: f64,
        /// The smallest allowed.
        min: f64,
        /// The largest allowed.
        max: f64,
        /// The unit of the value and the bounds.
        unit: &'static str,
    },
}

fn list(q: &[Quantity]) -> String {
    q.iter().map(|q| q.to_string()).collect::<Vec<_>>().join(", ")
}

impl PhysicsError {
    /// An [`PhysicsError::Inconsistent`] of `quantities` (the one to change first).
    pub fn inconsistent(quantities: &[Quantity], message: impl Into<String>) -> Self {
        Self::Inconsistent { quantities: quantities.to_vec(), message: message.into() }
    }
}
