//! The arm's recent motion: every link's pose after each physics step of
//! the last few milliseconds. A camera that integrates its exposure over
//! time (motion blur, a rolling shutter: [`crate::camera::shutter`])
//! renders the scene at instants between the steps, from
//! [`LinkTrajectory::at`].

use std::collections::VecDeque;

use crate::geometry::Pose;

/// Every link's pose at a few instants, oldest first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkTrajectory {
    /// (time s, `world_from_link` of every link), times increasing.
    samples: Vec<(f64, Vec<Pose>)>,
}

impl LinkTrajectory {
    /// A trajectory through `samples` (time s, `world_from_link`), which
    /// must be in increasing time.
    ///
    /// # Panics
    /// When the times do not increase.
    pub fn new(samples: Vec<(f64, Vec<Pose>)>) -> Self {
        assert!(
            samples.windows(2).all(|pair| pair[0].0 < pair[1].0),
            "a link trajectory's times increase"
        );
        Self { samples }
    }

    /// Whether it holds no instant.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Its first and last instants, s.
    pub fn span_s(&self) -> Option<(f64, f64)> {
        Some((self.samples.first()?.0, self.samples.last()?.0))
    }

    /// Every link's pose at `t_s`: between two recorded instants, each
    /// link's translation interpolated linearly and its rotation
    /// spherically (a physics step is short: the motion within it is
    /// close to a screw at constant rate); before the first instant the
    /// first, after the last the last (the arm at rest before the run
    /// began). `None` when the trajectory is empty.
    pub fn at(&self, t_s: f64) -> Option<Vec<Pose>> {
        let after = self.samples.partition_point(|(t, _)| *t <= t_s);
        if after == 0 {
            return Some(self.samples.first()?.1.clone());
        }
        let (t0, before) = &self.samples[after - 1];
        let Some((t1, next)) = self.samples.get(after) else {
            return Some(before.clone());
        };
        let fraction = (t_s - t0) / (t1 - t0);
        Some(
            before
                .iter()
                .zip(next)
                .map(|(a, b)| a.lerp_slerp(b, fraction))
                .collect(),
        )
    }
}

/// The recorder behind [`crate::physics::ArmSimulation::keep_link_history`]:
/// the instants of the last `window_s`, and the one just before them (so
/// that every instant of the window lies between two recorded ones).
#[derive(Clone, Debug)]
pub(super) struct LinkHistory {
    window_s: f64,
    samples: VecDeque<(f64, Vec<Pose>)>,
}

impl LinkHistory {
    /// How long it keeps, s.
    pub(super) fn window_s(&self) -> f64 {
        self.window_s
    }

    pub(super) fn new(window_s: f64) -> Self {
        Self {
            window_s,
            samples: VecDeque::new(),
        }
    }

    /// Records the links at `t_s`, after every instant recorded so far, and
    /// forgets what the window no longer needs.
    pub(super) fn record(&mut self, t_s: f64, world_from_link: Vec<Pose>) {
        self.samples.push_back((t_s, world_from_link));
        let oldest_needed = t_s - self.window_s;
        while self.samples.len() > 2 && self.samples[1].0 <= oldest_needed {
            self.samples.pop_front();
        }
    }

    pub(super) fn trajectory(&self) -> LinkTrajectory {
        LinkTrajectory {
            samples: self.samples.iter().cloned().collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn at_x(x: f64, angle: f64) -> Vec<Pose> {
        vec![Pose::from_parts(
            Translation3::new(x, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle),
        )]
    }

    #[test]
    fn between_instants_a_link_moves_at_constant_rate_and_holds_outside() {
        let trajectory = LinkTrajectory::new(vec![(0.0, at_x(0.0, 0.0)), (0.01, at_x(1.0, 0.2))]);
        let middle = &trajectory.at(0.0025).unwrap()[0];
        assert!((middle.translation.x - 0.25).abs() < 1e-12);
        assert!((middle.rotation.angle() - 0.05).abs() < 1e-12);
        assert_eq!(trajectory.at(-1.0).unwrap(), at_x(0.0, 0.0));
        assert_eq!(trajectory.at(0.01).unwrap(), at_x(1.0, 0.2));
        assert_eq!(trajectory.at(5.0).unwrap(), at_x(1.0, 0.2));
        assert_eq!(LinkTrajectory::default().at(0.0), None);
    }

    #[test]
    fn the_history_keeps_the_window_and_one_instant_before_it() {
        let mut history = LinkHistory::new(0.0025);
        for step in 0..10 {
            history.record(step as f64 * 0.001, at_x(step as f64, 0.0));
        }
        let trajectory = history.trajectory();
        // 9 ms now, the window from 6.5 ms: 6 ms (before it) to 9 ms.
        assert_eq!(trajectory.span_s(), Some((6.0 * 0.001, 9.0 * 0.001)));
        assert!((trajectory.at(0.0065).unwrap()[0].translation.x - 6.5).abs() < 1e-9);
    }
}
