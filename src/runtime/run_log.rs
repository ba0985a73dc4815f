//! The run's log: [`LogRow`], one per camera cycle, and the two tables made
//! of the rows, `log.csv` and `features.csv`.

use std::fmt::Write as _;

#[cfg(test)]
use nalgebra::DVector;

use super::control::ControlOutput;
use super::task::{ImageFeature, TrueError};
use super::{ArmState, Delivery};
use crate::geometry::Pose;
use crate::robot::LinkId;
use crate::robot::resolve::ResolveStatus;

/// One camera cycle of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    /// Simulated time of the capture, s.
    pub t_s: f64,
    /// What the cycle did: the control status (`servoing`,
    /// `no_measurement`, ...) or why perception got nothing
    /// (`frame_dropped`, `delaying`).
    pub status: &'static str,
    /// The status's detail.
    pub detail: String,
    /// Whether the joints were commanded to rest (no fresh command for
    /// `runtime.command_timeout_s`).
    pub held: bool,
    /// The image error the law saw, px (NaN when unmeasured).
    pub image_error_px: f64,
    /// TRUE position error, m.
    pub error_m: f64,
    /// TRUE rotation error, rad (0 for the stereo task).
    pub error_rad: f64,
    /// The commanded twist, world frame (v, ω) (NaN when none).
    pub twist_in_world: [f64; 6],
    /// What resolution did (`no_warning`, `scaled_for_velocity_limit`, ...).
    pub resolve: String,
    /// The Jacobian's condition number (NaN when no command).
    pub condition_number: f64,
    /// `world_from_effector`: the effector link's TRUE pose when the frames
    /// were taken (`malis.effector_link`, the tool flange).
    pub world_from_effector: Pose,
    /// The task's image features, measured and desired (empty when the
    /// cycle perceived nothing).
    pub features: Vec<ImageFeature>,
    /// Measured joint positions.
    pub q: Vec<f64>,
    /// Measured joint velocities.
    pub q_dot: Vec<f64>,
    /// Commanded joint velocities (NaN when none).
    pub command: Vec<f64>,
    /// The configuration indices of the joints whose actuator was
    /// saturated at its effort limit during the last physics step before
    /// the row.
    pub saturated: Vec<usize>,
}

impl LogRow {
    /// A row for the arm at `state` whose capture had `delivery`, with the
    /// effector link `effector`.
    pub fn new(
        state: &ArmState,
        effector: LinkId,
        delivery: Delivery,
        true_error: TrueError,
    ) -> Self {
        let dof = state.q.len();
        Self {
            t_s: state.t_s,
            status: delivery.name(),
            detail: String::new(),
            held: false,
            image_error_px: f64::NAN,
            error_m: true_error.position_m,
            error_rad: true_error.rotation_rad,
            twist_in_world: [f64::NAN; 6],
            resolve: String::new(),
            condition_number: f64::NAN,
            world_from_effector: state
                .world_from_link
                .get(effector.0)
                .copied()
                .unwrap_or_else(Pose::identity),
            features: Vec::new(),
            q: state.q.iter().copied().collect(),
            q_dot: state.q_dot.iter().copied().collect(),
            command: vec![f64::NAN; dof],
            saturated: state.saturated.clone(),
        }
    }

    /// The `saturated` column: the saturated joints' indices joined by
    /// `;`, empty when none.
    fn saturated_cell(&self) -> String {
        self.saturated
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(";")
    }

    /// Adds what the control stage did.
    pub fn fill(&mut self, output: &ControlOutput) {
        self.status = output.status.name();
        self.detail = output.status.detail().replace([',', '\n'], ";");
        self.image_error_px = output.image_error_px;
        self.features.clone_from(&output.features);
        if let Some(twist) = &output.twist_in_world {
            self.twist_in_world.copy_from_slice(twist.as_slice());
        }
        if let Some(command) = &output.command {
            self.command = command.velocities.iter().copied().collect();
            self.condition_number = command.condition_number;
            self.resolve = command
                .statuses
                .iter()
                .map(ResolveStatus::name)
                .collect::<Vec<_>>()
                .join(";");
        }
    }
}

/// Per joint, the rows with that joint saturated.
pub(super) fn saturated_rows(rows: &[LogRow]) -> Vec<usize> {
    let dof = rows.first().map_or(0, |row| row.q.len());
    let mut counts = vec![0; dof];
    for row in rows {
        for &joint in &row.saturated {
            if let Some(count) = counts.get_mut(joint) {
                *count += 1;
            }
        }
    }
    counts
}

/// `log.csv`: one row per camera cycle.
pub(crate) fn log_csv(rows: &[LogRow]) -> String {
    let dof = rows.first().map_or(0, |row| row.q.len());
    let mut text = String::from(
        "t_s,status,detail,held,image_error_px,error_m,error_deg,vx,vy,vz,wx,wy,wz,resolve,condition_number,ee_x,ee_y,ee_z,ee_qw,ee_qx,ee_qy,ee_qz",
    );
    for prefix in ["q", "qd", "cmd"] {
        for joint in 0..dof {
            let _ = write!(text, ",{prefix}{joint}");
        }
    }
    text.push_str(",saturated\n");
    for row in rows {
        let _ = write!(
            text,
            "{},{},{},{},{},{},{}",
            row.t_s,
            row.status,
            row.detail,
            row.held,
            row.image_error_px,
            row.error_m,
            row.error_rad.to_degrees()
        );
        for value in row.twist_in_world {
            let _ = write!(text, ",{value}");
        }
        let _ = write!(text, ",{},{}", row.resolve, row.condition_number);
        let (position, rotation) = (
            row.world_from_effector.translation.vector,
            row.world_from_effector.rotation.quaternion().coords,
        );
        // nalgebra stores (x, y, z, w); the log says (w, x, y, z).
        for value in position
            .iter()
            .chain([&rotation[3], &rotation[0], &rotation[1], &rotation[2]])
        {
            let _ = write!(text, ",{value}");
        }
        for value in row.q.iter().chain(&row.q_dot).chain(&row.command) {
            let _ = write!(text, ",{value}");
        }
        let _ = writeln!(text, ",{}", row.saturated_cell());
    }
    text
}

/// `features.csv`: one line per image feature per camera cycle, where it
/// was measured (u, v) and where the law wants it (u*, v*), pixels; NaN
/// when not measured (or the desired place not yet known).
pub(crate) fn features_csv(rows: &[LogRow]) -> String {
    let mut text = String::from("t_s,camera,feature,u_px,v_px,u_star_px,v_star_px\n");
    let nan = nalgebra::Vector2::repeat(f64::NAN);
    for row in rows {
        for feature in &row.features {
            let measured = feature.measured_px.unwrap_or(nan);
            let desired = feature.desired_px.unwrap_or(nan);
            let _ = writeln!(
                text,
                "{},{},{},{},{},{},{}",
                row.t_s, feature.camera, feature.name, measured.x, measured.y, desired.x, desired.y
            );
        }
    }
    text
}

/// A row at `t_s` with the joints `saturated` saturated (the rows of the
/// tests of the run's files).
#[cfg(test)]
pub(super) fn test_row(t_s: f64, saturated: Vec<usize>) -> LogRow {
    let state = ArmState {
        t_s,
        q: DVector::zeros(3),
        q_dot: DVector::zeros(3),
        world_from_link: Vec::new(),
        saturated,
        recent_links: Default::default(),
    };
    LogRow::new(
        &state,
        LinkId(0),
        Delivery::Delivered,
        TrueError {
            position_m: 0.1,
            rotation_rad: 0.0,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::test_row as row;
    use super::*;

    #[test]
    fn log_csv_lists_the_saturated_joints_of_every_row() {
        let rows = vec![row(0.0, vec![]), row(0.1, vec![0, 2]), row(0.2, vec![2])];
        let csv = log_csv(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",cmd2,saturated"), "{}", lines[0]);
        let last = |line: &str| line.rsplit(',').next().unwrap().to_owned();
        assert_eq!(last(lines[1]), "");
        assert_eq!(last(lines[2]), "0;2");
        assert_eq!(last(lines[3]), "2");
        for line in &lines {
            assert_eq!(line.split(',').count(), lines[0].split(',').count());
        }
        assert_eq!(saturated_rows(&rows), vec![1, 0, 2]);
        assert_eq!(saturated_rows(&[]), Vec::<usize>::new());
    }
}
