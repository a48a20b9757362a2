//! The arm's consistency checks at construction: the first mode and the loss branch tuned to
//! it, the weight the bellows can carry, and the mechanics step's stability (Heun) or resolution
//! (the linearly implicit step) against the arm's modes.

use super::*;

/// |R(hλ)| of Heun's method, R(z) = 1 + z + z²/2, for the slower-decaying root λ of
/// s² + c s + ω² = 0 (the one that limits stability).
fn heun_gain(c: f64, w2: f64, h: f64) -> f64 {
    let disc = c * c - 4.0 * w2;
    let roots: [(f64, f64); 2] = if disc >= 0.0 {
        let r = disc.sqrt();
        [(0.5 * (-c + r), 0.0), (0.5 * (-c - r), 0.0)]
    } else {
        let im = 0.5 * (-disc).sqrt();
        [(-0.5 * c, im), (-0.5 * c, -im)]
    };
    roots
        .iter()
        .map(|&(re, im)| {
            let (zr, zi) = (h * re, h * im);
            // 1 + z + z²/2 with z = zr + i zi.
            let (rr, ri) = (1.0 + zr + 0.5 * (zr * zr - zi * zi), zi + zr * zi);
            (rr * rr + ri * ri).sqrt()
        })
        .fold(0.0, f64::max)
}

impl ArmModel {
    /// Each bellows segment's small-amplitude stiffness: the spring's slope at rest, both creep
    /// branches, both slip elements stuck, and the loss branch at half its stiffness (its
    /// storage at ωτ = 1), N/m.
    pub(super) fn dynamic_stiffness(&self, sg: &Segment) -> f64 {
        let d = 1e-7;
        (sg.law.force(d) - sg.law.force(-d)) / (2.0 * d) + sg.creep_k[0] + sg.creep_k[1] + 2.0 * sg.slip_k + 0.5 * sg.loss_k
    }

    /// The lowest mode of the gravity-free arm at its straight rest pose under the segments'
    /// dynamic stiffness, rad/s.
    pub fn first_mode(&self) -> f64 {
        let nq = self.nq;
        let (mut k, mut m) = (Mq::zeros(), Mq::identity());
        let mut mz = [0.0; MAX_Z * MAX_Z];
        self.mass_matrix(&self.rest_q(), &[0.0; 2], 0.0, 0, &mut mz);
        for a in 0..nq {
            for b in 0..nq {
                m[(a, b)] = mz[a * MAX_Z + b];
            }
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                let kd = self.dynamic_stiffness(&self.seg[si][i]);
                let g = [1.0, -self.radius[si] * self.cos_t[i], -self.radius[si] * self.sin_t[i]];
                for a in 0..3 {
                    for b in 0..3 {
                        k[(3 * si + a, 3 * si + b)] += kd * g[a] * g[b];
                    }
                }
            }
        }
        let l_inv = m.cholesky().expect("mass matrix is SPD").l().try_inverse().expect("invertible");
        let s = l_inv * k * l_inv.transpose();
        let s = (s + s.transpose()) * 0.5;
        // Padding coordinates have K = 0 and unit mass: skip the zero eigenvalues they add.
        s.symmetric_eigenvalues().iter().copied().filter(|&e| e > 1e-9).fold(f64::INFINITY, f64::min).sqrt()
    }

    /// The damping's source: the bellows' elastomer dissipates a fraction η of its stored energy
    /// per radian of a cycle (loss factor). A Maxwell branch (spring k_d in series with a
    /// dashpot, relaxation time τ) has loss k_d ωτ/(1 + ω²τ²) and storage k_d ω²τ²/(1 + ω²τ²);
    /// with τ = 1/ω_1 it is lossiest at the arm's first mode, where k_d/2 of loss over
    /// k_dyn + k_d/2 of storage is η for k_d = 2 η k_dyn/(1 − η). Far above ω_1 it is a spring,
    /// so it adds no stiff damping rate to the explicit step (unlike a dashpot of the same loss).
    /// ω_1 depends on k_d's storage, so the two are found together (a fixed point, 4 rounds).
    pub(super) fn tune_loss_branch(&mut self, eta: f64) {
        for _ in 0..4 {
            let w1 = self.first_mode();
            for si in 0..self.s {
                for i in 0..self.nb {
                    let mut sg = self.seg[si][i];
                    sg.loss_k = 0.0;
                    sg.loss_k = 2.0 * eta * (self.dynamic_stiffness(&sg)) / (1.0 - eta);
                    self.seg[si][i] = sg;
                }
            }
            self.loss_tau = 1.0 / w1;
        }
    }

    /// Refuses an arm that cannot carry its own weight: the base section's bellows hold the
    /// whole arm and the heaviest payload; if their springs reach the compression (upright) or
    /// extension (hanging) limit before carrying it, the arm rests on its hard limits, where the
    /// chambers are squeezed towards their minimum volume and the gas diverges under actions.
    pub(super) fn check_weight(&self, a: &ArmParams) -> std::result::Result<(), PhysicsError> {
        let payload = self.payload_events.iter().map(|e| e.1).fold(self.payload0, f64::max);
        let mass: f64 = self.m_end[..self.s].iter().sum::<f64>() + payload;
        let weight = mass * a.gravity_m_s2;
        let (limit, capacity) = self.weight_capacity(a);
        if weight > capacity {
            return Err(PhysicsError::inconsistent(
                &[
                    Quantity::BellowsMass,
                    Quantity::TipPlateMass,
                    Quantity::ConstraintPlateMass,
                    Quantity::PayloadMass,
                    Quantity::Gravity,
                    Quantity::StiffnessCompression,
                ],
                format!(
                    "the arm and its payload ({mass:.3} kg, {weight:.1} N) are heavier than its base bellows carry at their \
                     {limit} limit ({capacity:.1} N): it would rest on its hard limits"
                ),
            ));
        }
        Ok(())
    }

    /// The limit the base section's bellows reach under weight ("extension" hanging,
    /// "compression" upright) and the force they carry there, N.
    fn weight_capacity(&self, a: &ArmParams) -> (&'static str, f64) {
        match a.mount {
            Mount::Hanging => ("extension", (0..self.nb).map(|i| self.seg[0][i].law.force(self.seg[0][i].law.x_max)).sum::<f64>()),
            Mount::Upright => ("compression", (0..self.nb).map(|i| -self.seg[0][i].law.force(self.seg[0][i].law.x_min)).sum::<f64>()),
        }
    }

    /// The heaviest payload the arm carries without resting on its hard limits (what
    /// the model refuses beyond at construction), kg; a reset's payload is checked against it.
    pub fn payload_capacity_kg(&self, a: &ArmParams) -> f64 {
        let arm: f64 = self.m_end[..self.s].iter().sum();
        (self.weight_capacity(a).1 / a.gravity_m_s2.max(1e-12) - arm).max(0.0)
    }

    /// Refuses a substep that cannot resolve the stiffest mode (Heun needs ω h well inside its
    /// stability region, and the fastest damping rate c/m likewise) or under which a mode grows.
    /// The inertia follows the pose, so this is checked where the arm can rest: straight at its
    /// free length with every spring at its stiffest (the hard limits engaged), both criteria;
    /// and straight at its collapsed length, where bending inertia (∝ l²) is least, with the
    /// springs' stiffness there (the limits just reached), for stability only (an overdamped
    /// motion of a light section that decays within a substep is stable, if not resolved). The
    /// payload only adds inertia and a slow swing. A transient that presses a collapsed arm into
    /// its limits sideways is not covered: `env/tests/extensa.rs` `random_actions_stay_physical`
    /// drives 10⁵ random actions through it at the default substep.
    pub(super) fn check_stability(&self, h: f64) -> std::result::Result<(), PhysicsError> {
        let mut short = self.rest_q();
        for si in 0..self.s {
            short[3 * si] = (0..self.nb).map(|i| self.seg[si][i].l0 + self.seg[si][i].law.x_min).fold(0.0, f64::max).max(1e-3);
        }
        self.check_stability_at(&self.rest_q(), |sg: &Segment| sg.law.max_stiffness(), h, true)?;
        self.check_stability_at(
            &short,
            |sg: &Segment| {
                let (x, d) = (sg.law.x_min, 1e-7);
                (sg.law.force(x + d) - sg.law.force(x - d)) / (2.0 * d)
            },
            h,
            false,
        )
    }

    /// Refuses a mechanics step of the linearly implicit integrator that does not resolve the
    /// arm's first mode (ω_1 h ≤ 0.5: at least 12 steps per period, where ROS2's phase and
    /// amplitude errors are below 0.1 % per period). ROS2 is L-stable, so the stiff modes
    /// (the hard limits on the light plates) bound nothing: they are damped, not resolved, as
    /// the physical damping of those modes also does within a few milliseconds.
    pub(super) fn check_resolution(&self, h: f64) -> std::result::Result<(), PhysicsError> {
        let w1 = self.first_mode();
        if w1 * h > 0.5 {
            return Err(PhysicsError::inconsistent(
                &[Quantity::MechanicsSubstep, Quantity::StiffnessExtension, Quantity::BellowsMass],
                format!("the arm's first mode (ω = {w1:.1} rad/s) needs a mechanics step ≤ {:.2e} s (ω h ≤ 0.5); got {h} s", 0.5 / w1),
            ));
        }
        Ok(())
    }

    pub(super) fn check_stability_at(
        &self,
        q: &[f64; MAX_Q],
        spring: impl Fn(&Segment) -> f64,
        h: f64,
        resolve: bool,
    ) -> std::result::Result<(), PhysicsError> {
        let nq = self.nq;
        let mut k = Mq::identity();
        let mut c = Mq::identity();
        let mut m = Mq::identity();
        let mut mz = [0.0; MAX_Z * MAX_Z];
        self.mass_matrix(q, &[0.0; 2], 0.0, 0, &mut mz);
        for a in 0..nq {
            for b in 0..nq {
                k[(a, b)] = 0.0;
                c[(a, b)] = 0.0;
                m[(a, b)] = mz[a * MAX_Z + b];
            }
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let kt = spring(sg) + sg.creep_k[0] + sg.creep_k[1] + sg.loss_k + 2.0 * sg.slip_k;
                let g = [1.0, -self.radius[si] * self.cos_t[i], -self.radius[si] * self.sin_t[i]];
                for a in 0..3 {
                    for b in 0..3 {
                        k[(3 * si + a, 3 * si + b)] += kt * g[a] * g[b];
                        c[(3 * si + a, 3 * si + b)] += sg.damping * g[a] * g[b];
                    }
                }
            }
        }
        let chol = m.cholesky().expect("mass matrix is SPD");
        let l_inv = chol.l().try_inverse().expect("invertible");
        let rate = |x: &Mq| -> f64 {
            let s = l_inv * x * l_inv.transpose();
            let sym = (s + s.transpose()) * 0.5;
            sym.symmetric_eigenvalues().iter().take(nq).fold(0.0_f64, |acc, e| acc.max(*e))
        };
        let mass_normalised = |x: &Mq| -> Mq {
            let s = l_inv * x * l_inv.transpose();
            (s + s.transpose()) * 0.5
        };
        // Unused (padding) coordinates have K = C = 0 and unit mass: they contribute 0.
        let omega = rate(&k).sqrt();
        let damp = rate(&c);
        if resolve && (omega * h > 1.0 || damp * h > 1.0) {
            return Err(PhysicsError::inconsistent(
                &[Quantity::Substep, Quantity::LimitStiffness, Quantity::ConstraintPlateMass, Quantity::Damping],
                format!(
                    "the stiffest mode (ω = {omega:.0} rad/s, damping rate {damp:.0} /s) needs substep ≤ {:.2e} s; got {h} s",
                    1.0 / omega.max(damp)
                ),
            ));
        }
        // Heun's amplification per substep for a mode s² + c s + ω² = 0 is |R(hλ)| with
        // R(z) = 1 + z + z²/2; on the imaginary axis |R(iωh)|² = 1 + (ωh)⁴/4 > 1, so an undamped
        // (or too lightly damped) mode grows without bound however small the substep. Each
        // mode of the mass-normalised stiffness (at its stiffest) is checked with its modal
        // damping; the creep branches also dissipate, so this errs on the side of refusing.
        let (kt, ct) = (mass_normalised(&k), mass_normalised(&c));
        let eig = kt.symmetric_eigen();
        for j in 0..MAX_Q {
            let w2 = eig.eigenvalues[j];
            if w2 <= 1e-9 * omega * omega {
                continue;
            }
            let phi = eig.eigenvectors.column(j);
            let cm = (phi.transpose() * ct * phi)[(0, 0)];
            let gain = heun_gain(cm, w2, h);
            if gain > 1.0 + 1e-12 {
                let w = w2.sqrt();
                return Err(PhysicsError::inconsistent(
                    &[Quantity::Damping, Quantity::Substep, Quantity::StiffnessExtension, Quantity::LimitStiffness],
                    format!(
                        "a mode at ω = {w:.0} rad/s with damping rate {cm:.3} /s grows by {gain:.6} per substep of the \
                         explicit Heun step (an undamped mode always grows): more damping or a smaller substep"
                    ),
                ));
            }
        }
        Ok(())
    }
}
