//! The observation layout: where each quantity sits in a task's observation vector.

use crate::scenario::Robot;
use crate::sim::Model;

/// Where each quantity sits in a task's observation vector: the one description of the layout,
/// used by the env that writes observations and by every policy that reads them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObsLayout {
    /// Number of chambers.
    pub chambers: usize,
    /// Which plant family the layout is for.
    pub family: ObsFamily,
}

/// The observation families: what a robot's sensors give.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsFamily {
    /// ExtenSA: IMU u = α cos β, v = α sin β (rad), wire L (m); pressures (kPa); u*, v* (rad), L* (m).
    Extensa,
    /// BHA: cable lengths (m); pressures (kPa); target lengths (m).
    Bha,
    /// The bench: pressures (kPa) only.
    Bench,
}

/// A block of consecutive observation entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsBlock {
    /// ExtenSA: the IMU's u = α cos β and v = α sin β (rad) and the wire sensor's L (m).
    Pose,
    /// The pressure sensors, kPa gauge, one per chamber.
    Pressures,
    /// ExtenSA: the reference u*, v* (rad) and L* (m).
    TargetPose,
    /// BHA: the cable potentiometers' chamber lengths, m, one per chamber.
    Lengths,
    /// BHA: the target chamber lengths, m, one per chamber.
    TargetLengths,
}

impl ObsBlock {
    /// Its name (Python's `obs_layout` key).
    pub fn name(self) -> &'static str {
        match self {
            ObsBlock::Pose => "pose",
            ObsBlock::Pressures => "pressures",
            ObsBlock::TargetPose => "target_pose",
            ObsBlock::Lengths => "lengths",
            ObsBlock::TargetLengths => "target_lengths",
        }
    }

    /// Its number of entries with `chambers` chambers.
    pub fn len(self, chambers: usize) -> usize {
        match self {
            ObsBlock::Pose | ObsBlock::TargetPose => 3,
            _ => chambers,
        }
    }
}

impl ObsLayout {
    /// The layout of `model`'s observations.
    pub fn of(model: &Model) -> Self {
        let family = match (model.scenario.params.scenario.robot, model.plant.arm().is_some()) {
            (Robot::Bha, _) => ObsFamily::Bha,
            (_, true) => ObsFamily::Extensa,
            (_, false) => ObsFamily::Bench,
        };
        Self { chambers: model.chambers(), family }
    }

    /// The blocks of the observation, in order, each with where it starts: the one description
    /// of the order, from which [`crate::task::Task::observation_space`] builds the space and
    /// every index below is read.
    pub fn blocks(&self) -> impl Iterator<Item = (ObsBlock, usize)> {
        use ObsBlock::*;
        let order: &[ObsBlock] = match self.family {
            ObsFamily::Extensa => &[Pose, Pressures, TargetPose],
            ObsFamily::Bha => &[Lengths, Pressures, TargetLengths],
            ObsFamily::Bench => &[Pressures],
        };
        let n = self.chambers;
        order.iter().scan(0, move |start, &b| {
            let at = *start;
            *start += b.len(n);
            Some((b, at))
        })
    }

    /// Where `block` starts, when the observation has it.
    pub fn start_of(&self, block: ObsBlock) -> Option<usize> {
        self.blocks().find(|&(b, _)| b == block).map(|(_, at)| at)
    }

    /// Each block's name with its range of indices, in order (what Python's `obs_layout` gives).
    pub fn named_ranges(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
        self.blocks().map(|(b, at)| (b.name(), at..at + b.len(self.chambers))).collect()
    }

    /// Length of the observation vector.
    pub fn len(&self) -> usize {
        self.blocks().map(|(b, _)| b.len(self.chambers)).sum()
    }

    /// Whether the observation is empty (never, for a valid model).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Index of the first pressure reading (kPa gauge); `chambers` of them follow.
    pub fn pressures(&self) -> usize {
        self.start_of(ObsBlock::Pressures).expect("every observation has its pressures")
    }

    /// ExtenSA: index of the measured (u, v, L); BHA and bench: none.
    pub fn pose(&self) -> Option<usize> {
        self.start_of(ObsBlock::Pose)
    }

    /// ExtenSA: index of the reference (u*, v*, L*).
    pub fn target_pose(&self) -> Option<usize> {
        self.start_of(ObsBlock::TargetPose)
    }

    /// BHA: index of the measured chamber lengths (m).
    pub fn lengths(&self) -> Option<usize> {
        self.start_of(ObsBlock::Lengths)
    }

    /// BHA: index of the target chamber lengths (m).
    pub fn target_lengths(&self) -> Option<usize> {
        self.start_of(ObsBlock::TargetLengths)
    }

    /// The measured pressures of `obs`, kPa gauge.
    pub fn pressures_of<'a>(&self, obs: &'a [f32]) -> &'a [f32] {
        &obs[self.pressures()..self.pressures() + self.chambers]
    }

    /// ExtenSA: the measured (α, β, L) decoded from the IMU's (u, v) and the wire sensor.
    pub fn pose_of(&self, obs: &[f32]) -> Option<(f64, f64, f64)> {
        self.pose().map(|k| uvl_to_abl(obs, k))
    }

    /// ExtenSA: the reference (α*, β*, L*) decoded from (u*, v*, L*).
    pub fn target_pose_of(&self, obs: &[f32]) -> Option<(f64, f64, f64)> {
        self.target_pose().map(|k| uvl_to_abl(obs, k))
    }

    /// BHA: the measured chamber lengths, m.
    pub fn lengths_of<'a>(&self, obs: &'a [f32]) -> Option<&'a [f32]> {
        self.lengths().map(|k| &obs[k..k + self.chambers])
    }

    /// BHA: the target chamber lengths, m.
    pub fn target_lengths_of<'a>(&self, obs: &'a [f32]) -> Option<&'a [f32]> {
        self.target_lengths().map(|k| &obs[k..k + self.chambers])
    }
}

fn uvl_to_abl(obs: &[f32], k: usize) -> (f64, f64, f64) {
    let (u, v, l) = (obs[k] as f64, obs[k + 1] as f64, obs[k + 2] as f64);
    (u.hypot(v), v.atan2(u), l)
}
