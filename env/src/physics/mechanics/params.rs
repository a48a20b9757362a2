//! The arm's parameter tables (a scenario's `[arm]`, `[payload]`, `[tip_force]` and their
//! enums): units, defaults and ranges, from which [`super::ArmModel::new`] derives the model.

crate::param_enum! {
    /// How the mechanics are integrated.
    pub enum Integrator {
        /// Heun (explicit trapezoidal) on the coupled gas–arm state at the physics substep: the
        /// reference. Its step is pinned by the stiffest mode (the hard limits on the light plates).
        Heun = "heun",
        /// A linearly implicit two-stage Rosenbrock (W-)method, ROS2 (Verwer et al. 1999, SIAM J.
        /// Sci. Comput. 20(4):1456), at `sim.mechanics_substep_s`, with the bellows' analytic
        /// tangent stiffness and damping and the chambers' gas spring in its matrix; the
        /// pneumatics keep their substep, driven by the mechanics' cubic Hermite dense output.
        Rosenbrock = "rosenbrock",
    }
}

crate::param_enum! {
    /// Whether a chamber's bellows runs through every section or belongs to one.
    pub enum ChamberSpan {
        /// One bellows per chamber through all sections (ExtenSA: 6 chambers).
        AllSections = "all_sections",
        /// Each section has its own chambers (BHA: 3 × 3).
        OwnSection = "own_section",
    }
}

crate::param_enum! {
    /// Which way the arm points: gravity along the base frame's z axis or against it.
    pub enum Mount {
        /// Hanging from its base (ExtenSA): gravity along +z, stretching the arm.
        Hanging = "hanging",
        /// Standing on its base (BHA): gravity along −z, compressing the arm.
        Upright = "upright",
    }
}

crate::param_table! {
    /// The arm's structure and bellows material (defaults: the ExtenSA).
    pub struct ArmParams {
        /// Constant-curvature sections in the chain (ExtenSA: 3, between its constraint plates).
        sections: usize = 3, range = [1, 4];
        /// Bellows per section, equally spaced at θ_i = 2π i / n.
        bellows_per_section: usize = 6, range = [3, 6];
        /// Whether each chamber's bellows spans all sections or one.
        chamber_span: ChamberSpan = ChamberSpan::AllSections;
        /// Whether the arm hangs or stands.
        mount: Mount = Mount::Hanging;
        /// Distance from the arm's axis to each bellows' axis.
        radius_m: f64 = 0.07, range = [0.005, 0.5], unit = "m";
        /// Per-section radius overriding radius_m (one per section; empty: all radius_m).
        radius_per_section_m: Vec<f64> = Vec::new(), range = [0.005, 0.5], unit = "m";
        /// Per-section factor on the effective area (a tapering trunk; empty: all 1).
        area_scale_per_section: Vec<f64> = Vec::new(), range = [0.05, 20.0];
        /// Free (unpressurised, unloaded) length of a bellows, whole length.
        free_length_m: f64 = 0.40, range = [0.02, 3.0], unit = "m";
        /// Effective area A of a bellows: pressure force P·A, volume change A·dλ.
        effective_area_cm2: f64 = 16.6, range = [0.1, 500.0], unit = "cm²";
        /// Relaxed stiffness of a whole bellows in compression.
        stiffness_compression_n_m: f64 = 540.0, range = [1.0, 1e6], unit = "N/m";
        /// Relaxed stiffness of a whole bellows well into extension (stiffer than in compression).
        stiffness_extension_n_m: f64 = 5000.0, range = [1.0, 1e6], unit = "N/m";
        /// Extension beyond the free length (whole bellows) at which the stiffening starts.
        stiffening_onset_m: f64 = 0.04, range = [0.0, 1.0], unit = "m";
        /// Extension over which the stiffness goes from the compression to the extension value.
        stiffening_width_m: f64 = 0.04, range = [1e-4, 0.5], unit = "m";
        /// Hard limit: length of a fully collapsed bellows (whole length).
        min_length_m: f64 = 0.10, range = [0.0, 3.0], unit = "m";
        /// Hard limit: length of a fully stretched bellows (whole length).
        max_length_m: f64 = 0.55, range = [0.02, 5.0], unit = "m";
        /// Extra stiffness of a whole bellows beyond either hard limit.
        limit_stiffness_n_m: f64 = 3000.0, range = [0.0, 1e7], unit = "N/m";
        /// Length over which a hard limit engages.
        limit_width_m: f64 = 0.005, range = [1e-4, 0.1], unit = "m";
        /// Viscous damping of a whole bellows (not identified: the floor the stiff hard-limit modes need under the explicit step).
        damping_n_s_m: f64 = 1.1, range = [0.0, 1e5], unit = "N·s/m";
        /// Loss factor η of the bellows' elastomer at the arm's first mode, carried by a Maxwell branch tuned to that mode (0: none).
        loss_factor: f64 = 0.1, range = [0.0, 0.9];
        /// Creep: stiffness of the fast Maxwell branch (whole bellows).
        creep_fast_stiffness_n_m: f64 = 60.0, range = [0.0, 1e6], unit = "N/m";
        /// Creep: relaxation time of the fast Maxwell branch.
        creep_fast_time_s: f64 = 1.5, range = [0.001, 1e4], unit = "s";
        /// Creep: stiffness of the slow Maxwell branch (whole bellows).
        creep_slow_stiffness_n_m: f64 = 40.0, range = [0.0, 1e6], unit = "N/m";
        /// Creep: relaxation time of the slow Maxwell branch.
        creep_slow_time_s: f64 = 15.0, range = [0.001, 1e5], unit = "s";
        /// Hysteresis: stiffness of each of the two Maxwell-slip elements (whole bellows).
        slip_stiffness_n_m: f64 = 250.0, range = [0.0, 1e6], unit = "N/m";
        /// Hysteresis: slip force of the first element.
        slip_force_small_n: f64 = 0.7, range = [0.0, 1e4], unit = "N";
        /// Hysteresis: slip force of the second element.
        slip_force_large_n: f64 = 2.0, range = [0.0, 1e4], unit = "N";
        /// Material drift: largest relative softening that use accumulates (0 disables drift).
        drift_softening: f64 = 0.0, range = [0.0, 0.5];
        /// Material drift: segment travel (Σ|dλ|) over which the softening approaches its maximum.
        drift_travel_m: f64 = 20.0, range = [0.001, 1e6], unit = "m";
        /// Material drift: time constant of the recovery at rest.
        drift_recovery_s: f64 = 3600.0, range = [1.0, 1e8], unit = "s";
        /// Manufacturing spread: relative standard deviation of each bellows' stiffness.
        spread_stiffness: f64 = 0.06, range = [0.0, 0.5];
        /// Manufacturing spread: relative standard deviation of each bellows' effective area.
        spread_area: f64 = 0.03, range = [0.0, 0.3];
        /// Manufacturing spread: standard deviation of each bellows' free length.
        spread_length_m: f64 = 0.004, range = [0.0, 0.1], unit = "m";
        /// Seed of this particular robot's manufacturing spread (fixed per model, not per episode).
        spread_seed: u64 = 7;
        /// Mass of the end plate (with IMU and force-sensor mount).
        tip_plate_mass_kg: f64 = 0.25, range = [0.001, 100.0], unit = "kg";
        /// Mass of each intermediate constraint plate.
        constraint_plate_mass_kg: f64 = 0.03, range = [0.001, 100.0], unit = "kg";
        /// Mass of one whole bellows, lumped equally at the section ends it spans.
        bellows_mass_kg: f64 = 0.06, range = [0.0, 100.0], unit = "kg";
        /// Radius of the plates (their rotational inertia is that of a thin disc).
        plate_radius_m: f64 = 0.1, range = [0.001, 2.0], unit = "m";
        /// Gravitational acceleration along the hanging arm.
        gravity_m_s2: f64 = 9.80665, range = [0.0, 30.0], unit = "m/s²";
    }
}

crate::param_table! {
    /// A change of the attached payload.
    pub struct PayloadEvent {
        /// Time of the change.
        t_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
        /// Total payload mass from then on.
        mass_kg: f64 = 0.0, range = [0.0, 20.0], unit = "kg";
    }
}

crate::param_table! {
    /// The payload: a weight hung by a rod (cable) from a hook below the end plate's force
    /// sensor, swinging as a spherical pendulum; a hand lowers it onto the hook or lifts it off.
    pub struct PayloadParams {
        /// Payload at reset (hanging at rest).
        mass_kg: f64 = 0.0, range = [0.0, 20.0], unit = "kg";
        /// Distance of the hook below the end plate's centre along the tip axis (force sensor and hook).
        offset_m: f64 = 0.08, range = [0.0, 1.0], unit = "m";
        /// Length from the hook to the payload's centre of mass (cable and hanger), hanging plumb.
        cable_length_m: f64 = 0.05, range = [0.005, 2.0], unit = "m";
        /// Damping ratio of the payload's small swing (friction at the hook).
        swing_damping_ratio: f64 = 0.02, range = [0.0, 2.0];
        /// Time the hand takes to hand a payload change over to the hook (0: at once).
        attach_s: f64 = 0.5, range = [0.0, 60.0], unit = "s";
        /// Changes during the episode, in time order (times and masses may be randomised).
        events: Vec<PayloadEvent> = Vec::new();
    }
}

crate::param_table! {
    /// A force pulse at a section end: a half-sine F(t) = F sin(π (t − t0)/d), or, with a ramp
    /// time r > 0, a push that is held — raised-cosine ramps of r up and down around a plateau
    /// at F (as a hand pushes the arm to a posture, holds it there, and lets go).
    pub struct TipPulse {
        /// Start of the pulse.
        t_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
        /// Duration of the pulse.
        duration_s: f64 = 1.0, range = [1e-3, 1e5], unit = "s";
        /// Ramp time of a held push (0: a half-sine pulse); at most half the duration.
        ramp_s: f64 = 0.0, range = [0.0, 5e4], unit = "s";
        /// Peak force in the base frame (x, y lateral; z along the arm's base axis).
        force_n: Vec<f64> = vec![0.0, 0.0, 0.0], range = [-1000.0, 1000.0], unit = "N";
        /// Section whose end is pushed (1 = the first from the base; 0 = the last, the tip).
        section: usize = 0, range = [0, 4];
    }
}

crate::param_table! {
    /// External forces on the end plate.
    pub struct TipForceParams {
        /// Force pulses.
        pulses: Vec<TipPulse> = Vec::new();
    }
}
