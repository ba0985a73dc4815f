//! Identity tracking of many same-coloured markers (e.g. the 16 markers of
//! a target object seen by a wrist camera).
//!
//! Each frame: predict every track with constant velocity, gate blobs by
//! distance, and assign blobs to tracks with an optimal (Hungarian)
//! assignment that minimises the total squared distance, where leaving a
//! track unmatched costs its squared gate. Then each track is classified as
//! tracked, re-acquired, merged or lost.

use serde::Serialize;

use crate::vision::VisionError;
use crate::vision::detect::Blob;

/// Weight of the old value in the exponential average of a track's
/// reference area.
const AREA_SMOOTHING: f64 = 0.8;

/// Tracker thresholds.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerParams {
    /// A blob can be assigned to a track only if its centroid is within
    /// this distance of the track's predicted position. Positive, finite.
    pub gate_px: f64,
    /// The gate of a track that has missed frames widens by this much per
    /// missed frame. Non-negative, finite.
    pub gate_growth_px_per_frame: f64,
    /// Upper bound of the widened gate; at least `gate_px`, finite.
    pub max_gate_px: f64,
    /// Weight of the previous velocity when a new measurement arrives, in
    /// `[0, 1)`: 0 uses the last displacement only.
    pub velocity_smoothing: f64,
    /// A blob whose weighted area exceeds this multiple of the track's
    /// reference area is taken as several merged markers. Greater than 1.
    pub merge_area_ratio: f64,
    /// A track without a match coasts at its last velocity for at most this
    /// many frames, then its prediction stays put (a servo loop that holds
    /// when features are lost stops the image motion too). Unlimited by
    /// default.
    pub max_coast_frames: usize,
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            gate_px: 8.0,
            gate_growth_px_per_frame: 1.0,
            max_gate_px: 16.0,
            velocity_smoothing: 0.3,
            merge_area_ratio: 1.4,
            max_coast_frames: usize::MAX,
        }
    }
}

impl TrackerParams {
    /// Checks the ranges documented on each field.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad = |name, value: f64, reason| {
            Err(VisionError::InvalidParameter {
                name,
                value: value.to_string(),
                reason,
            })
        };
        if !(self.gate_px.is_finite() && self.gate_px > 0.0) {
            return bad("gate_px", self.gate_px, "must be positive and finite");
        }
        if !(self.gate_growth_px_per_frame.is_finite() && self.gate_growth_px_per_frame >= 0.0) {
            return bad(
                "gate_growth_px_per_frame",
                self.gate_growth_px_per_frame,
                "must be non-negative and finite",
            );
        }
        if !(self.max_gate_px.is_finite() && self.max_gate_px >= self.gate_px) {
            return bad(
                "max_gate_px",
                self.max_gate_px,
                "must be finite and at least gate_px",
            );
        }
        if !(0.0..1.0).contains(&self.velocity_smoothing) {
            return bad(
                "velocity_smoothing",
                self.velocity_smoothing,
                "must be in [0, 1)",
            );
        }
        if !(self.merge_area_ratio.is_finite() && self.merge_area_ratio > 1.0) {
            return bad(
                "merge_area_ratio",
                self.merge_area_ratio,
                "must be finite and greater than 1",
            );
        }
        Ok(())
    }
}

/// What happened to a track in the last update. `observation` is the index
/// of the blob in the sequence passed to [`Tracker::update`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum TrackStatus {
    /// Created from the initial correspondence; no update yet.
    Initialized,
    /// Matched to a clean blob; the position is that blob's centroid.
    Tracked {
        /// Index of the matched blob.
        observation: usize,
    },
    /// Matched again after `frames_missing` frames without a clean match.
    Reacquired {
        /// Index of the matched blob.
        observation: usize,
        /// How many frames the track had been lost or merged.
        frames_missing: usize,
    },
    /// Its blob is shared with other tracks (one blob claimed by two
    /// tracks, or a blob whose area or shape says several discs). The
    /// position is the prediction, not the blob's centroid. Tracks with the
    /// same `observation` are merged together.
    Merged {
        /// Index of the merged blob.
        observation: usize,
    },
    /// No blob within the gate; the position is the prediction.
    Lost {
        /// Consecutive frames without a clean match, this one included.
        frames_missing: usize,
    },
}

/// One marker's identity and state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Track {
    /// The marker's index in the initial positions.
    pub id: usize,
    /// Measured centroid when tracked or re-acquired this frame, otherwise
    /// the constant-velocity prediction.
    pub position_px: [f64; 2],
    /// Estimated image velocity.
    pub velocity_px_per_frame: [f64; 2],
    /// Outcome of the last update.
    pub status: TrackStatus,
    /// Exponential average of the weighted area of its clean matches;
    /// `None` before the first.
    pub reference_area_px: Option<f64>,
    #[serde(skip)]
    last_measured_px: Option<[f64; 2]>,
    #[serde(skip)]
    frames_missing: usize,
}

impl Track {
    /// Whether the last update matched it to a clean blob (tracked or
    /// re-acquired), i.e. whether `position_px` is a measurement.
    pub fn is_measured(&self) -> bool {
        matches!(
            self.status,
            TrackStatus::Tracked { .. } | TrackStatus::Reacquired { .. }
        )
    }

    /// Consecutive frames without a clean match (0 when measured).
    pub fn frames_missing(&self) -> usize {
        self.frames_missing
    }

    /// Whether the track may claim a blob assigned to another track as
    /// shared: only tracks that were seen (alone or merged) last frame do,
    /// so a long-lost track never turns its neighbours into "merged".
    fn can_claim(&self) -> bool {
        !matches!(self.status, TrackStatus::Lost { .. })
    }

    /// Takes `obs`, a clean blob of its own, as this frame's measurement:
    /// velocity (averaged over the frames missed), status, position and
    /// reference area.
    fn measure(&mut self, obs: &Observation, params: &TrackerParams) {
        if let Some(last) = self.last_measured_px {
            let frames = (self.frames_missing + 1) as f64;
            let s = params.velocity_smoothing;
            for ((velocity, now), then) in self
                .velocity_px_per_frame
                .iter_mut()
                .zip(obs.centroid_px)
                .zip(last)
            {
                *velocity = s * *velocity + (1.0 - s) * (now - then) / frames;
            }
        }
        self.status = if self.frames_missing > 0 {
            TrackStatus::Reacquired {
                observation: obs.index,
                frames_missing: self.frames_missing,
            }
        } else {
            TrackStatus::Tracked {
                observation: obs.index,
            }
        };
        self.position_px = obs.centroid_px;
        self.last_measured_px = Some(obs.centroid_px);
        self.frames_missing = 0;
        self.reference_area_px =
            Some(self.reference_area_px.map_or(obs.weighted_area_px, |area| {
                AREA_SMOOTHING * area + (1.0 - AREA_SMOOTHING) * obs.weighted_area_px
            }));
    }

    /// Misses a clean match this frame: moves to `prediction` (stopping
    /// after `max_coast_frames`), merged into the blob `merged_into` (its
    /// index in the update's sequence) or lost.
    fn coast(&mut self, prediction: [f64; 2], merged_into: Option<usize>, params: &TrackerParams) {
        self.position_px = prediction;
        self.frames_missing += 1;
        if self.frames_missing >= params.max_coast_frames {
            self.velocity_px_per_frame = [0.0, 0.0];
        }
        self.status = match merged_into {
            Some(observation) => TrackStatus::Merged { observation },
            None => TrackStatus::Lost {
                frames_missing: self.frames_missing,
            },
        };
    }
}

/// Reusable Hungarian (Kuhn–Munkres with potentials, O(rows² · cols))
/// solver for the rectangular assignment problem.
#[derive(Clone, Debug, Default)]
pub struct AssignmentSolver {
    row_potential: Vec<f64>,
    col_potential: Vec<f64>,
    row_of_col: Vec<usize>,
    way: Vec<usize>,
    min_slack: Vec<f64>,
    used: Vec<bool>,
    col_of_row: Vec<usize>,
}

impl AssignmentSolver {
    /// Assigns each of `rows` rows a distinct column of `cols >= rows`,
    /// minimising the total cost; `cost` is row-major, `rows * cols` long.
    /// Returns the column of each row.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] if `rows > cols`, the length is
    /// wrong, or a cost is not finite.
    pub fn solve(
        &mut self,
        cost: &[f64],
        rows: usize,
        cols: usize,
    ) -> Result<&[usize], VisionError> {
        if rows > cols {
            return Err(VisionError::InvalidParameter {
                name: "rows",
                value: format!("{rows} rows > {cols} columns"),
                reason: "the assignment needs at least as many columns as rows",
            });
        }
        if Some(cost.len()) != rows.checked_mul(cols) {
            return Err(VisionError::InvalidParameter {
                name: "cost",
                value: format!("{} entries", cost.len()),
                reason: "the cost matrix must have rows * cols entries",
            });
        }
        if let Some(bad) = cost.iter().find(|c| !c.is_finite()) {
            return Err(VisionError::InvalidParameter {
                name: "cost",
                value: bad.to_string(),
                reason: "every cost must be finite",
            });
        }
        // 1-based arrays; column 0 is the virtual column of the row being
        // inserted.
        let reset = |v: &mut Vec<f64>, len: usize, x: f64| {
            v.clear();
            v.resize(len, x);
        };
        reset(&mut self.row_potential, rows + 1, 0.0);
        reset(&mut self.col_potential, cols + 1, 0.0);
        self.row_of_col.clear();
        self.row_of_col.resize(cols + 1, 0);
        self.way.clear();
        self.way.resize(cols + 1, 0);
        for row in 1..=rows {
            self.row_of_col[0] = row;
            let mut col0 = 0;
            reset(&mut self.min_slack, cols + 1, f64::INFINITY);
            self.used.clear();
            self.used.resize(cols + 1, false);
            loop {
                self.used[col0] = true;
                let row0 = self.row_of_col[col0];
                let (mut delta, mut col1) = (f64::INFINITY, 0);
                for col in 1..=cols {
                    if self.used[col] {
                        continue;
                    }
                    let slack = cost[(row0 - 1) * cols + col - 1]
                        - self.row_potential[row0]
                        - self.col_potential[col];
                    if slack < self.min_slack[col] {
                        self.min_slack[col] = slack;
                        self.way[col] = col0;
                    }
                    if self.min_slack[col] < delta {
                        delta = self.min_slack[col];
                        col1 = col;
                    }
                }
                if col1 == 0 {
                    return Err(VisionError::InvalidParameter {
                        name: "cost",
                        value: "non-finite potentials".to_string(),
                        reason: "costs too large for f64 arithmetic",
                    });
                }
                for col in 0..=cols {
                    if self.used[col] {
                        self.row_potential[self.row_of_col[col]] += delta;
                        self.col_potential[col] -= delta;
                    } else {
                        self.min_slack[col] -= delta;
                    }
                }
                col0 = col1;
                if self.row_of_col[col0] == 0 {
                    break;
                }
            }
            while col0 != 0 {
                let col1 = self.way[col0];
                self.row_of_col[col0] = self.row_of_col[col1];
                col0 = col1;
            }
        }
        self.col_of_row.clear();
        self.col_of_row.resize(rows, 0);
        for col in 1..=cols {
            let row = self.row_of_col[col];
            if row != 0 {
                self.col_of_row[row - 1] = col - 1;
            }
        }
        Ok(&self.col_of_row)
    }
}

/// A blob as the tracker sees it.
#[derive(Clone, Copy, Debug)]
struct Observation {
    /// Position in the sequence passed to [`Tracker::update`].
    index: usize,
    centroid_px: [f64; 2],
    weighted_area_px: f64,
    merged_shape: bool,
}

/// Keeps the identity of same-coloured markers across frames.
#[derive(Clone, Debug)]
pub struct Tracker {
    params: TrackerParams,
    tracks: Vec<Track>,
    observations: Vec<Observation>,
    cost: Vec<f64>,
    solver: AssignmentSolver,
    predicted: Vec<[f64; 2]>,
    gates_sq: Vec<f64>,
    assigned: Vec<Option<usize>>,
    shared: Vec<bool>,
}

/// Squared distance between two points.
fn distance_sq(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

impl Tracker {
    /// One track per initial position (the known correspondence, e.g. the
    /// projection of the object model); track `id` = index. The positions
    /// are where the markers are expected in the first frame passed to
    /// [`Tracker::update`]; velocities start at zero.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] for a non-finite position or bad
    /// `params`.
    pub fn new(
        initial_positions_px: &[[f64; 2]],
        params: TrackerParams,
    ) -> Result<Self, VisionError> {
        params.validate()?;
        if let Some(bad) = initial_positions_px
            .iter()
            .find(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(VisionError::InvalidParameter {
                name: "initial_positions_px",
                value: format!("{bad:?}"),
                reason: "positions must be finite",
            });
        }
        let tracks = initial_positions_px
            .iter()
            .enumerate()
            .map(|(id, &position_px)| Track {
                id,
                position_px,
                velocity_px_per_frame: [0.0, 0.0],
                status: TrackStatus::Initialized,
                reference_area_px: None,
                last_measured_px: None,
                frames_missing: 0,
            })
            .collect();
        Ok(Self {
            params,
            tracks,
            observations: Vec::new(),
            cost: Vec::new(),
            solver: AssignmentSolver::default(),
            predicted: Vec::new(),
            gates_sq: Vec::new(),
            assigned: Vec::new(),
            shared: Vec::new(),
        })
    }

    /// The tracks, in id order.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The thresholds in use.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// Advances every track by one frame using this frame's blobs (usually
    /// `detections.blobs_of(class)`); returns the updated tracks.
    pub fn update<'b>(&mut self, blobs: impl IntoIterator<Item = &'b Blob>) -> &[Track] {
        self.predict();
        self.gate(blobs);
        self.assign();
        self.mark_shared();
        for i in 0..self.tracks.len() {
            self.update_track(i);
        }
        &self.tracks
    }

    /// Each track's constant-velocity prediction, and its squared gate,
    /// widened for the frames it has missed up to `max_gate_px`.
    fn predict(&mut self) {
        let params = &self.params;
        self.predicted.clear();
        self.gates_sq.clear();
        for track in &self.tracks {
            self.predicted.push([
                track.position_px[0] + track.velocity_px_per_frame[0],
                track.position_px[1] + track.velocity_px_per_frame[1],
            ]);
            let widened =
                params.gate_px + params.gate_growth_px_per_frame * track.frames_missing as f64;
            self.gates_sq.push(widened.min(params.max_gate_px).powi(2));
        }
    }

    /// This frame's observations: the blobs inside some track's gate.
    fn gate<'b>(&mut self, blobs: impl IntoIterator<Item = &'b Blob>) {
        let (predicted, gates_sq) = (&self.predicted, &self.gates_sq);
        // Only blobs inside some gate can be assigned or shared; the rest
        // (other markers, noise) never enter the cost matrix.
        self.observations.clear();
        self.observations.extend(
            blobs
                .into_iter()
                .enumerate()
                .filter(|(_, blob)| {
                    predicted
                        .iter()
                        .zip(gates_sq)
                        .any(|(&p, &g)| distance_sq(p, blob.centroid_px) <= g)
                })
                .map(|(index, blob)| Observation {
                    index,
                    centroid_px: blob.centroid_px,
                    weighted_area_px: blob.weighted_area_px,
                    merged_shape: blob.flags.merged,
                }),
        );
    }

    /// The optimal assignment of observations to tracks: `assigned[i]` is
    /// the observation track `i` takes, if any.
    fn assign(&mut self) {
        let params = &self.params;
        let (n_tracks, n_obs) = (self.tracks.len(), self.observations.len());
        // Square cost matrix [tracks | dummy rows] x [blobs | dummy cols]:
        // a track may take a gated blob (squared distance) or stay
        // unmatched (its squared gate); dummy rows absorb unmatched blobs
        // at no cost. Out-of-gate pairs cost more than any alternative.
        let n = n_tracks + n_obs;
        let forbidden = 2.0 * params.max_gate_px.powi(2) + 1.0;
        self.cost.clear();
        self.cost.resize(n * n, 0.0);
        for (i, (&p, &gate_sq)) in self.predicted.iter().zip(&self.gates_sq).enumerate() {
            let row = &mut self.cost[i * n..(i + 1) * n];
            for (c, obs) in row.iter_mut().zip(&self.observations) {
                let d2 = distance_sq(p, obs.centroid_px);
                *c = if d2 <= gate_sq { d2 } else { forbidden };
            }
            row[n_obs..].fill(gate_sq);
        }
        self.assigned.clear();
        match self.solver.solve(&self.cost, n, n) {
            Ok(col_of_row) => self.assigned.extend(
                col_of_row[..n_tracks]
                    .iter()
                    .enumerate()
                    .map(|(i, &j)| (j < n_obs && self.cost[i * n + j] < forbidden).then_some(j)),
            ),
            // Unreachable with finite positions; treat as "nothing matched".
            Err(_) => self.assigned.resize(n_tracks, None),
        }
    }

    /// Which observations are shared by several markers (`shared[j]`).
    fn mark_shared(&mut self) {
        let params = &self.params;
        // A blob is shared if its shape or area says several discs, or if a
        // track that was seen last frame has no blob of its own but this one
        // in its gate.
        self.shared.clear();
        self.shared
            .extend(self.observations.iter().map(|o| o.merged_shape));
        for (track, assigned) in self.tracks.iter().zip(&self.assigned) {
            if let (Some(j), Some(area)) = (*assigned, track.reference_area_px)
                && self.observations[j].weighted_area_px > params.merge_area_ratio * area
            {
                self.shared[j] = true;
            }
        }
        for i in 0..self.tracks.len() {
            if self.assigned[i].is_some() || !self.tracks[i].can_claim() {
                continue;
            }
            for j in 0..self.observations.len() {
                if self.assigned.contains(&Some(j))
                    && distance_sq(self.predicted[i], self.observations[j].centroid_px)
                        <= self.gates_sq[i]
                {
                    self.shared[j] = true;
                }
            }
        }
    }

    /// The shared observation nearest to track `i`'s prediction inside its
    /// gate.
    fn nearest_shared_in_gate(&self, i: usize) -> Option<usize> {
        let (prediction, gate_sq) = (self.predicted[i], self.gates_sq[i]);
        (0..self.observations.len())
            .filter(|&j| {
                self.shared[j]
                    && distance_sq(prediction, self.observations[j].centroid_px) <= gate_sq
            })
            .min_by(|&a, &b| {
                distance_sq(prediction, self.observations[a].centroid_px)
                    .total_cmp(&distance_sq(prediction, self.observations[b].centroid_px))
            })
    }

    /// Classifies track `i` and updates it: measured by its own clean blob,
    /// or coasting on its prediction, merged into the blob it took or the
    /// nearest shared one in its gate, else lost.
    fn update_track(&mut self, i: usize) {
        match self.assigned[i] {
            Some(j) if !self.shared[j] => {
                let obs = self.observations[j];
                self.tracks[i].measure(&obs, &self.params);
            }
            assigned => {
                let merged_into = assigned
                    .or_else(|| self.nearest_shared_in_gate(i))
                    .map(|j| self.observations[j].index);
                let prediction = self.predicted[i];
                self.tracks[i].coast(prediction, merged_into, &self.params);
            }
        }
    }
}
