//! A hand that moves the arm: an interaction model with its own stiffness and damping that
//! grips a contact point (a section end), carries it along a scripted path, holds it there and
//! lets go, pulling with at most a set force.
//!
//! A person guiding a robot by the hand is an impedance, not a force source: the hand follows
//! its intended path x*(t) and pushes back in proportion to how far the arm is from it,
//! F = w(t) · sat(k_h (x* − x) + c_h (ẋ* − ẋ), F_max). So a stiff controller that resists meets
//! a growing force (up to the limit) and hardly moves, and a compliant one follows the hand with
//! little force: the difference the BHA paper's Fig. 8 is about, which a prescribed force
//! profile cannot show (it moves a yielding arm without limit and a resisting one not at all).
//!
//! - The grip engages over `grip_s` (a raised-cosine weight w from 0 to 1), gripping the contact
//!   point where it is at `t_s`: there is no jump when the hand takes hold.
//! - The path moves the gripped point by `displacement_m` over `move_s` (raised cosine), holds
//!   it for `hold_s`, then the grip fades over `release_s`.
//! - Defaults: an adult's hand holding a posture has an endpoint stiffness of the order of
//!   300 N/m (200–700 N/m in the horizontal plane, Mussa-Ivaldi, Hogan & Bizzi 1985, J.
//!   Neurosci. 5(10):2732) and a viscosity of the order of 10 N·s/m (2–20 N·s/m, Tsuji et al.
//!   1995, Biol. Cybern. 72:475); the force limit (20 N) is a firm push, of the order of what
//!   collaborative-robot guidance assumes. The path (how far, how fast) is a scenario choice.

use super::kinematics::V3;
use super::MAX_SECTIONS;
use crate::physics::{PhysicsError, Quantity};
use serde::{Deserialize, Serialize};

crate::param_table! {
    /// One move of the hand: grip a section end at `t_s`, carry it by `displacement_m`, hold, let go.
    pub struct HandMove {
        /// When the hand grips the contact point.
        t_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
        /// How far the hand carries the gripped point, base frame (x, y lateral; z along the base axis).
        displacement_m: Vec<f64> = vec![0.1, 0.0, 0.0], range = [-2.0, 2.0], unit = "m";
        /// Time the grip takes to engage (its weight rises 0 → 1 as a raised cosine).
        grip_s: f64 = 0.3, range = [1e-3, 60.0], unit = "s";
        /// Time to carry the point over the displacement (raised-cosine path), after the grip.
        move_s: f64 = 1.5, range = [1e-3, 600.0], unit = "s";
        /// Time the hand holds the point at the end of its path.
        hold_s: f64 = 3.5, range = [0.0, 1e5], unit = "s";
        /// Time the grip takes to fade when the hand lets go.
        release_s: f64 = 1.0, range = [1e-3, 60.0], unit = "s";
        /// Section whose end the hand grips (1 = the first from the base; 0 = the last, the tip).
        section: usize = 0, range = [0, 4];
    }
}

crate::param_table! {
    /// A hand that moves the arm (an impedance: stiffness, damping and a force limit).
    pub struct HandParams {
        /// Stiffness of the hand's grip about its intended path (a human hand holding a posture: 200–700 N/m).
        stiffness_n_m: f64 = 300.0, range = [0.0, 5000.0], unit = "N/m";
        /// Damping of the grip relative to the path's velocity (a human hand: 2–20 N·s/m).
        damping_n_s_m: f64 = 10.0, range = [0.0, 200.0], unit = "N·s/m";
        /// Largest force the hand applies (the spring-damper force is scaled down to it).
        max_force_n: f64 = 20.0, range = [0.0, 1000.0], unit = "N";
        /// The moves, in time order, each ending before the next begins.
        moves: Vec<HandMove> = Vec::new();
    }
}

/// One move, derived: start, grip, move, hold and release times (s), displacement (m) and the
/// index of the gripped section end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Move {
    /// Grip time, s.
    pub t0: f64,
    /// Grip engagement time, s.
    pub grip: f64,
    /// Path time, s.
    pub travel: f64,
    /// Hold time, s.
    pub hold: f64,
    /// Release time, s.
    pub release: f64,
    /// Displacement, m.
    pub d: V3,
    /// Gripped section end (0-based from the base).
    pub end: usize,
}

impl Move {
    /// When the grip has faded completely, s.
    pub fn end_s(&self) -> f64 {
        self.t0 + self.grip + self.travel + self.hold + self.release
    }

    /// Grip weight w(t) in [0, 1] and the path's progress s(t) in [0, 1] with its rate, 1/s.
    fn profile(&self, t: f64) -> (f64, f64, f64) {
        use std::f64::consts::PI;
        let rc = |x: f64| 0.5 * (1.0 - (PI * x.clamp(0.0, 1.0)).cos());
        let tau = t - self.t0;
        let released = self.grip + self.travel + self.hold;
        let w = if tau < self.grip {
            rc(tau / self.grip)
        } else if tau < released {
            1.0
        } else {
            1.0 - rc((tau - released) / self.release)
        };
        let x = (tau - self.grip) / self.travel;
        let (s, ds) = if x <= 0.0 {
            (0.0, 0.0)
        } else if x >= 1.0 {
            (1.0, 0.0)
        } else {
            (rc(x), 0.5 * PI * (PI * x).sin() / self.travel)
        };
        (w, s, ds)
    }
}

/// The hand, derived from [`HandParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hand {
    /// Grip stiffness, N/m.
    pub k: f64,
    /// Grip damping, N·s/m.
    pub c: f64,
    /// Force limit, N.
    pub f_max: f64,
    /// The moves, in time order.
    pub moves: Vec<Move>,
}

/// The hand's state: where it gripped the current move's contact point, and how many moves
/// have begun.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HandState {
    /// The contact point's position when the hand gripped it (the path's start), m.
    pub anchor: V3,
    /// Moves whose grip has begun.
    pub gripped: u32,
}

impl Hand {
    /// Derives the hand for an arm of `sections` sections, substep `h` (s) and lumped masses at
    /// the section ends `m_end` (kg): the moves must fit in time order, and the grip's stiffness
    /// and damping must be resolvable by the explicit substep. The effective mass of the arm at a
    /// section end is at least the mass lumped there (the kinetic energy is at least that
    /// mass's), so ω² ≤ k / m_end and the damping rate ≤ c / m_end bound the grip's own modes;
    /// both are held to ω h ≤ 0.5 and c h / m ≤ 0.5.
    pub fn new(p: &HandParams, sections: usize, h: f64, m_end: &[f64; MAX_SECTIONS]) -> Result<Self, PhysicsError> {
        let mut moves = Vec::with_capacity(p.moves.len());
        let mut prev_end = f64::NEG_INFINITY;
        for (k, m) in p.moves.iter().enumerate() {
            let (d, end) = super::build::vector_at_section(
                Quantity::HandMoveDisplacement(k),
                &m.displacement_m,
                Quantity::HandMoveSection(k),
                m.section,
                sections,
            )?;
            if m.t_s < prev_end {
                return Err(PhysicsError::inconsistent(
                    &[Quantity::HandMoveTime(k), Quantity::HandMoveTime(k - 1)],
                    format!("a move must begin after the previous one has let go (at {prev_end} s), got {} s", m.t_s),
                ));
            }
            let mv = Move { t0: m.t_s, grip: m.grip_s, travel: m.move_s, hold: m.hold_s, release: m.release_s, d, end };
            prev_end = mv.end_s();
            let mass = m_end[end];
            let (wh, ch) = ((p.stiffness_n_m / mass).sqrt() * h, p.damping_n_s_m * h / mass);
            if wh > 0.5 || ch > 0.5 {
                return Err(PhysicsError::inconsistent(
                    &[Quantity::HandStiffness, Quantity::HandDamping, Quantity::Substep, Quantity::HandMoveSection(k)],
                    format!(
                        "the grip on a section end of {mass:.3} kg gives ω h = {wh:.2} and c h / m = {ch:.2} with a {h} s \
                         substep; both must be ≤ 0.5 (a softer grip or a smaller substep)"
                    ),
                ));
            }
            moves.push(mv);
        }
        Ok(Self { k: p.stiffness_n_m, c: p.damping_n_s_m, f_max: p.max_force_n, moves })
    }

    /// Whether the hand ever acts.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.moves.is_empty()
    }

    /// Begins the moves due by time `t`: each grips its contact point where `ends` (the section
    /// ends' positions now) puts it.
    #[inline]
    pub fn advance(&self, t: f64, ends: impl Fn() -> [V3; MAX_SECTIONS], st: &mut HandState) {
        while let Some(m) = self.moves.get(st.gripped as usize) {
            if m.t0 > t + 1e-12 {
                break;
            }
            st.anchor = ends()[m.end];
            st.gripped += 1;
        }
    }

    /// The move acting at time `t`, if any.
    #[inline]
    pub fn active(&self, t: f64, st: &HandState) -> Option<&Move> {
        let m = self.moves.get((st.gripped as usize).checked_sub(1)?)?;
        (t < m.end_s()).then_some(m)
    }

    /// The path point and its velocity at time `t` for the move `m` gripped at `anchor`.
    pub fn target(m: &Move, anchor: &V3, t: f64) -> (V3, V3) {
        let (_, s, ds) = m.profile(t);
        let mut x = [0.0; 3];
        let mut v = [0.0; 3];
        for k in 0..3 {
            x[k] = anchor[k] + s * m.d[k];
            v[k] = ds * m.d[k];
        }
        (x, v)
    }

    /// The hand's force on the contact point of the active move at position `x` and velocity
    /// `v` (m, m/s), N: w(t) · sat(k (x* − x) + c (ẋ* − ẋ), F_max).
    #[inline]
    pub fn force(&self, m: &Move, st: &HandState, t: f64, x: &V3, v: &V3) -> V3 {
        let (w, ..) = m.profile(t);
        let (xs, vs) = Self::target(m, &st.anchor, t);
        let mut f = [0.0; 3];
        for k in 0..3 {
            f[k] = self.k * (xs[k] - x[k]) + self.c * (vs[k] - v[k]);
        }
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let scale = if norm > self.f_max { w * self.f_max / norm } else { w };
        [f[0] * scale, f[1] * scale, f[2] * scale]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand(moves: Vec<HandMove>) -> Result<Hand, PhysicsError> {
        let p = HandParams { moves, ..HandParams::default() };
        Hand::new(&p, 3, 1e-4, &[0.2; MAX_SECTIONS])
    }

    #[test]
    fn the_grip_engages_and_fades_smoothly_and_the_path_ends_at_the_displacement() {
        let h = hand(vec![HandMove { t_s: 1.0, ..HandMove::default() }]).unwrap();
        let m = h.moves[0];
        let (w0, s0, _) = m.profile(1.0);
        assert_eq!((w0, s0), (0.0, 0.0), "nothing at the grip");
        let (w, s, _) = m.profile(1.0 + m.grip + 0.5 * m.travel);
        assert!((w - 1.0).abs() < 1e-12 && (s - 0.5).abs() < 1e-12, "halfway: {w} {s}");
        let (w, s, ds) = m.profile(1.0 + m.grip + m.travel + 0.5 * m.hold);
        assert_eq!((w, s, ds), (1.0, 1.0, 0.0), "holding");
        let (w, ..) = m.profile(m.end_s() - 1e-9);
        assert!(w < 1e-6, "let go: {w}");
        // The path's rate is the derivative of its progress (central difference).
        let t = 1.0 + m.grip + 0.3 * m.travel;
        let e = 1e-6;
        let num = (m.profile(t + e).1 - m.profile(t - e).1) / (2.0 * e);
        assert!((num - m.profile(t).2).abs() < 1e-6, "{num} vs {}", m.profile(t).2);
    }

    #[test]
    fn the_force_is_a_spring_damper_about_the_path_limited_in_magnitude() {
        let h = hand(vec![HandMove { t_s: 0.0, displacement_m: vec![0.1, 0.0, 0.0], ..HandMove::default() }]).unwrap();
        let m = h.moves[0];
        let st = HandState { anchor: [0.0, 0.0, -0.5], gripped: 1 };
        let t = m.grip + m.travel + 1.0; // holding at the end of the path
                                         // 2 cm short of the path's end, at rest: k · 0.02 = 6 N toward it.
        let f = h.force(&m, &st, t, &[0.08, 0.0, -0.5], &[0.0; 3]);
        assert!((f[0] - 6.0).abs() < 1e-9 && f[1] == 0.0 && f[2] == 0.0, "{f:?}");
        // Moving away at 1 m/s adds c · 1 = 10 N.
        let f = h.force(&m, &st, t, &[0.08, 0.0, -0.5], &[-1.0, 0.0, 0.0]);
        assert!((f[0] - 16.0).abs() < 1e-9, "{f:?}");
        // 50 cm short: 150 N asked, 20 N given, in the same direction.
        let f = h.force(&m, &st, t, &[-0.4, 0.0, -0.5], &[0.0; 3]);
        assert!((f[0] - 20.0).abs() < 1e-9, "{f:?}");
    }

    #[test]
    fn moves_grip_where_the_point_is_and_in_order() {
        let h = hand(vec![HandMove { t_s: 1.0, ..HandMove::default() }, HandMove { t_s: 10.0, ..HandMove::default() }]).unwrap();
        let mut st = HandState::default();
        h.advance(0.5, || [[9.0; 3]; MAX_SECTIONS], &mut st);
        assert_eq!(st.gripped, 0);
        assert!(h.active(0.5, &st).is_none());
        let mut ends = [[0.0; 3]; MAX_SECTIONS];
        ends[2] = [0.1, 0.2, -0.6];
        h.advance(1.0, || ends, &mut st);
        assert_eq!((st.gripped, st.anchor), (1, [0.1, 0.2, -0.6]), "gripped the tip where it was");
        assert!(h.active(2.0, &st).is_some() && h.active(h.moves[0].end_s(), &st).is_none());
        // At the grip the force is zero: no jump.
        let f = h.force(&h.moves[0], &st, 1.0, &ends[2], &[0.0; 3]);
        assert_eq!(f, [0.0; 3]);
    }

    #[test]
    fn overlapping_moves_and_a_grip_too_stiff_for_the_substep_are_refused() {
        let e = hand(vec![HandMove { t_s: 1.0, ..HandMove::default() }, HandMove { t_s: 2.0, ..HandMove::default() }]).unwrap_err();
        assert!(matches!(&e, PhysicsError::Inconsistent { quantities, .. } if quantities[0] == Quantity::HandMoveTime(1)), "{e}");
        let p = HandParams { stiffness_n_m: 5000.0, moves: vec![HandMove::default()], ..HandParams::default() };
        let e = Hand::new(&p, 3, 5e-3, &[0.01; MAX_SECTIONS]).unwrap_err();
        assert!(matches!(&e, PhysicsError::Inconsistent { quantities, .. } if quantities[0] == Quantity::HandStiffness), "{e}");
    }
}
