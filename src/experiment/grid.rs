//! Inclusive `START:STOP:STEP` grids, as the sweep flags take them.

use std::fmt;
use std::str::FromStr;

/// An inclusive arithmetic grid START, START+STEP, ... up to STOP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// First value.
    pub start: f64,
    /// Last value (included when it lies on the grid).
    pub stop: f64,
    /// Spacing, positive.
    pub step: f64,
}

impl Grid {
    /// The values of the grid, STOP included up to rounding.
    pub fn values(&self) -> Vec<f64> {
        let count = ((self.stop - self.start) / self.step + 1e-9).floor() as usize + 1;
        (0..count)
            .map(|i| self.start + self.step * i as f64)
            .collect()
    }
}

impl fmt::Display for Grid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.start, self.stop, self.step)
    }
}

/// A `START:STOP:STEP` that is not a grid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GridError {
    /// Not three parts.
    #[error("'{text}' is not START:STOP:STEP")]
    NotThreeParts {
        /// The text.
        text: String,
    },
    /// A part is not a finite number.
    #[error("'{part}' in '{text}' is not a finite number")]
    NotANumber {
        /// The part.
        part: String,
        /// The text.
        text: String,
    },
    /// STEP is zero or negative.
    #[error("STEP must be positive in '{text}'")]
    StepNotPositive {
        /// The text.
        text: String,
    },
    /// STOP is below START.
    #[error("STOP is below START in '{text}'")]
    StopBelowStart {
        /// The text.
        text: String,
    },
    /// More than a million values.
    #[error("'{text}' has more than a million values")]
    TooManyValues {
        /// The text.
        text: String,
    },
}

impl FromStr for Grid {
    type Err = GridError;
    fn from_str(text: &str) -> Result<Self, GridError> {
        let owned = || text.to_owned();
        let parts: Vec<&str> = text.split(':').collect();
        let [start, stop, step] = parts.as_slice() else {
            return Err(GridError::NotThreeParts { text: owned() });
        };
        let number = |part: &str| {
            part.trim()
                .parse::<f64>()
                .ok()
                .filter(|value| value.is_finite())
                .ok_or_else(|| GridError::NotANumber {
                    part: part.to_owned(),
                    text: owned(),
                })
        };
        let grid = Grid {
            start: number(start)?,
            stop: number(stop)?,
            step: number(step)?,
        };
        if grid.step <= 0.0 {
            return Err(GridError::StepNotPositive { text: owned() });
        }
        if grid.stop < grid.start {
            return Err(GridError::StopBelowStart { text: owned() });
        }
        if (grid.stop - grid.start) / grid.step > 1e6 {
            return Err(GridError::TooManyValues { text: owned() });
        }
        Ok(grid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_angles() {
        let grid: Grid = "0:30:2".parse().unwrap();
        let values = grid.values();
        assert_eq!(values.len(), 16);
        assert_eq!(values[15], 30.0);
    }

    #[test]
    fn rejects_bad_grids() {
        for bad in ["5:1:2", "0:10:0", "0:10:-1", "0:10", "a:1:1", "0:inf:1"] {
            assert!(bad.parse::<Grid>().is_err(), "{bad}");
        }
    }
}
