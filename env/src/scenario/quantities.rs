//! Where each physical quantity of a construction check lives in a scenario: the physics name
//! quantities ([`Quantity`]), the scenario knows the fields that set them and the files that
//! set those fields.

use crate::error::{Error, ScenarioError};
use crate::physics::pneumatics::source::PumpKind;
use crate::physics::{PhysicsError, Quantity};

/// The dotted field path that sets `q` (`Quantity::TubeLength` → `tube.length_m`; an indexed
/// quantity gets its entry's index, `Quantity::PayloadEventTime(2)` → `payload.events.2.t_s`).
pub fn field_path(q: Quantity) -> String {
    use Quantity::*;
    let fixed = match q {
        Substep => "sim.substep_s",
        MechanicsSubstep => "sim.mechanics_substep_s",
        MechanicsIntegrator => "sim.mechanics",
        ControlPeriod => "sim.control_period_s",
        ChamberCount => "chamber.count",
        DeadVolume => "chamber.dead_volume_ml",
        InitialPressure => "chamber.initial_pressure_kpa",
        ValveConductance => "valve.sonic_conductance_dm3_s_bar",
        TubeLength => "tube.length_m",
        TubeInnerDiameter => "tube.inner_diameter_mm",
        TubeSegments => "tube.segments",
        ManifoldVolume => "tube.manifold_volume_ml",
        SensorLocation => "pressure_sensor.location",
        ReservoirVolume(PumpKind::Supply) => "supply.reservoir_volume_l",
        ReservoirVolume(PumpKind::Vacuum) => "vacuum.reservoir_volume_l",
        Sections => "arm.sections",
        BellowsPerSection => "arm.bellows_per_section",
        ChamberSpan => "arm.chamber_span",
        MinLength => "arm.min_length_m",
        FreeLength => "arm.free_length_m",
        MaxLength => "arm.max_length_m",
        RadiusPerSection => "arm.radius_per_section_m",
        AreaScalePerSection => "arm.area_scale_per_section",
        BellowsMass => "arm.bellows_mass_kg",
        TipPlateMass => "arm.tip_plate_mass_kg",
        ConstraintPlateMass => "arm.constraint_plate_mass_kg",
        PayloadMass => "payload.mass_kg",
        Gravity => "arm.gravity_m_s2",
        StiffnessCompression => "arm.stiffness_compression_n_m",
        StiffnessExtension => "arm.stiffness_extension_n_m",
        LimitStiffness => "arm.limit_stiffness_n_m",
        Damping => "arm.damping_n_s_m",
        HandStiffness => "hand.stiffness_n_m",
        HandDamping => "hand.damping_n_s_m",
        PayloadEventTime(k) => return format!("payload.events.{k}.t_s"),
        PulseForce(k) => return format!("tip_force.pulses.{k}.force_n"),
        PulseSection(k) => return format!("tip_force.pulses.{k}.section"),
        PulseRamp(k) => return format!("tip_force.pulses.{k}.ramp_s"),
        PulseDuration(k) => return format!("tip_force.pulses.{k}.duration_s"),
        HandMoveTime(k) => return format!("hand.moves.{k}.t_s"),
        HandMoveDisplacement(k) => return format!("hand.moves.{k}.displacement_m"),
        HandMoveSection(k) => return format!("hand.moves.{k}.section"),
    };
    fixed.to_string()
}

/// A physics refusal as the scenario error a user acts on: each quantity named by its field,
/// the error's file the one that set the first (`file` gives a field's file).
pub fn physics_error(e: PhysicsError, file: &dyn Fn(&str) -> String) -> Error {
    let se = match e {
        PhysicsError::Inconsistent { quantities, message } => {
            let fields: Vec<String> = quantities.into_iter().map(field_path).collect();
            ScenarioError::Inconsistent { file: file(fields.first().map_or("", String::as_str)), fields, message }
        }
        PhysicsError::OutOfRange { quantity, value, min, max, unit } => {
            let path = field_path(quantity);
            ScenarioError::OutOfRange { file: file(&path), path, value, min, max, unit: unit.into() }
        }
    };
    Error::Scenario(se)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// Every quantity names a field the schema has (a schedule's entry as its `[]` row).
    #[test]
    fn every_quantity_names_a_field_of_the_schema() {
        use Quantity::*;
        let rows: Vec<String> = Scenario::reference().into_iter().map(|r| r.path).collect();
        let all = [
            Substep,
            MechanicsSubstep,
            MechanicsIntegrator,
            ControlPeriod,
            ChamberCount,
            DeadVolume,
            InitialPressure,
            ValveConductance,
            TubeLength,
            TubeInnerDiameter,
            TubeSegments,
            ManifoldVolume,
            SensorLocation,
            ReservoirVolume(PumpKind::Supply),
            ReservoirVolume(PumpKind::Vacuum),
            Sections,
            BellowsPerSection,
            ChamberSpan,
            MinLength,
            FreeLength,
            MaxLength,
            RadiusPerSection,
            AreaScalePerSection,
            BellowsMass,
            TipPlateMass,
            ConstraintPlateMass,
            PayloadMass,
            Gravity,
            StiffnessCompression,
            StiffnessExtension,
            LimitStiffness,
            Damping,
            PayloadEventTime(3),
            PulseForce(3),
            PulseSection(3),
            PulseRamp(3),
            PulseDuration(3),
            HandMoveTime(3),
            HandMoveDisplacement(3),
            HandMoveSection(3),
            HandStiffness,
            HandDamping,
        ];
        for q in all {
            let path = field_path(q).replace(".3.", "[].");
            assert!(rows.contains(&path), "{q:?} → {path} is not a scenario field");
        }
        assert_eq!(field_path(PayloadEventTime(2)), "payload.events.2.t_s");
    }

    /// The error names the fields in the physics' order, and its file is the first field's.
    #[test]
    fn a_physics_error_names_its_fields_and_the_file_of_the_first() {
        let e = PhysicsError::inconsistent(&[Quantity::TubeLength, Quantity::ControlPeriod], "too long");
        let file = |p: &str| if p == "tube.length_m" { "rig.toml".to_string() } else { "base.toml".to_string() };
        match physics_error(e, &file) {
            Error::Scenario(ScenarioError::Inconsistent { file, fields, message }) => {
                assert_eq!((file.as_str(), message.as_str()), ("rig.toml", "too long"));
                assert_eq!(fields, ["tube.length_m", "sim.control_period_s"]);
            }
            other => panic!("{other:?}"),
        }
        let e = PhysicsError::OutOfRange { quantity: Quantity::InitialPressure, value: 9.0, min: 0.0, max: 2.0, unit: "kPa" };
        match physics_error(e, &file) {
            Error::Scenario(ScenarioError::OutOfRange { file, path, value, min, max, unit }) => {
                assert_eq!((file.as_str(), path.as_str(), unit.as_str()), ("base.toml", "chamber.initial_pressure_kpa", "kPa"));
                assert_eq!((value, min, max), (9.0, 0.0, 2.0));
            }
            other => panic!("{other:?}"),
        }
    }
}
