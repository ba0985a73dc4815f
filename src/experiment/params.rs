//! The checks of the sweeps' parameters, one per parameter, in the library:
//! each sweep's parameter type validates itself
//! ([`RotationParams::validate`](crate::experiment::stereo::RotationParams::validate),
//! [`OffsetParams::validate`](crate::experiment::stereo::OffsetParams::validate),
//! [`PhysicsSweep::validate`](crate::experiment::physics_sweep::PhysicsSweep::validate),
//! [`EyeInHandSweepParams::validate`](crate::experiment::eye_in_hand::EyeInHandSweepParams::validate))
//! and owns its bounds and defaults as constants, which the command line's
//! flags and the Python package's keywords take theirs from.
//!
//! A value out of bounds is a [`ParamError`] naming the parameter by its
//! library name (`dt`, `t_max`, `angles`, `levels`); each front end shows
//! that name its own way ([`ParamError::message_with`]): the command line
//! as the flag (`--t-max`), Python as the keyword (`t_max`).

use std::fmt;

/// The seed of every sweep's draws when none is given.
pub const DEFAULT_SEED: u64 = 1;

/// Which value of a parameter is wrong.
#[derive(Clone, Debug, PartialEq)]
pub enum Faulty {
    /// The parameter's value, as text.
    Value(String),
    /// One item of the parameter's list, as text.
    Item(String),
    /// The parameter as a whole (a list that is empty, too long, or names
    /// an item twice; a bound two parameters share).
    Whole,
}

/// What is wrong with a parameter's value. Each reads after the value it
/// is about: "0.5 is not a level in [0, 1]".
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamProblem {
    /// A count outside `min..=max`.
    #[error("not a whole number from {min} to {max}")]
    Count {
        /// The smallest count.
        min: usize,
        /// The largest count.
        max: usize,
    },
    /// A number outside `[min, max]`, in `unit`; `why` the bound is there.
    #[error("not a number from {min} to {max}{unit}{why}")]
    Number {
        /// The smallest value.
        min: f64,
        /// The largest value.
        max: f64,
        /// The unit, with its leading space (` s`, ` px`).
        unit: &'static str,
        /// Why the bound is there, with its leading `: ` (or empty).
        why: &'static str,
    },
    /// A duration outside (0, `max`] s.
    #[error("not a duration in (0, {max}] s")]
    Duration {
        /// The longest duration, s.
        max: f64,
    },
    /// A speed outside (0, `max`] m/s.
    #[error("not a speed in (0, {max}] m/s")]
    Speed {
        /// The highest speed, m/s.
        max: f64,
    },
    /// A time step outside `[min, max]` s.
    #[error("not a step from {min} to {max} seconds")]
    Step {
        /// The shortest step, s.
        min: f64,
        /// The longest step, s.
        max: f64,
    },
    /// A calibration error level outside `[min, max]`.
    #[error("not a level in [{min}, {max}]")]
    Level {
        /// The lowest level.
        min: f64,
        /// The highest level.
        max: f64,
    },
    /// A ramp of the switching rule outside [0, δ].
    #[error("not a ramp in [0, {delta}] (δ = {delta})")]
    Ramp {
        /// δ of the switching rule.
        delta: f64,
    },
    /// A switching threshold δ outside (0, `max`].
    #[error("not a threshold δ in (0, {max}]")]
    Threshold {
        /// The largest δ.
        max: f64,
    },
    /// A value outside `[min, max)`, in `unit`.
    #[error("outside [{min}, {max}){unit}")]
    OutsideOpen {
        /// The smallest value.
        min: f64,
        /// The bound the values stay below.
        max: f64,
        /// The unit, with its leading space.
        unit: &'static str,
    },
    /// A value outside `[min, max]`, in `unit`.
    #[error("outside [{min}, {max}]{unit}")]
    Outside {
        /// The smallest value.
        min: f64,
        /// The largest value.
        max: f64,
        /// The unit, with its leading space.
        unit: &'static str,
    },
    /// No item in a list that needs one.
    #[error("no {what} given")]
    Empty {
        /// What an item is, singular (`law`, `level`).
        what: &'static str,
    },
    /// More items than a list may have.
    #[error("{count} {what} given, at most {max} allowed")]
    TooMany {
        /// The items given.
        count: usize,
        /// The most allowed.
        max: usize,
        /// What the items are, plural (`levels`, `angles`).
        what: &'static str,
    },
    /// An item given twice.
    #[error("'{item}' is given twice")]
    Twice {
        /// The item.
        item: String,
    },
    /// More integration steps per trajectory than allowed (`t_max / dt`).
    #[error(
        "t_max {t_max_s} / dt {dt_s} is {steps:.0} RK4 steps per trajectory, more than the {max:.0} allowed: raise dt or lower t_max"
    )]
    TooManySteps {
        /// The trajectory's duration, s.
        t_max_s: f64,
        /// The step, s.
        dt_s: f64,
        /// `t_max_s / dt_s`.
        steps: f64,
        /// The most steps allowed.
        max: f64,
    },
}

/// A sweep's parameter out of its bounds: which parameter (by its library
/// name: `dt`, `t_max`, `angles`, ...), which of its values, and what is
/// wrong. Its `Display` names the parameter by that name; a front end
/// names it its own way with [`ParamError::message_with`].
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// The parameter, by its library name: `points`, `laws`, `types`,
    /// `angles`, `offsets`, `directions`, `starts`, `dt`, `t_max`, `vmax`,
    /// `focal`, `trials`, `levels`, `delta_ramp`, `deltas`.
    pub param: &'static str,
    /// Which of its values is wrong.
    pub faulty: Faulty,
    /// What is wrong.
    pub problem: ParamProblem,
}

impl ParamError {
    /// `param`'s value `value` is wrong.
    pub fn value(param: &'static str, value: impl fmt::Display, problem: ParamProblem) -> Self {
        Self {
            param,
            faulty: Faulty::Value(value.to_string()),
            problem,
        }
    }

    /// The item `item` of `param`'s list is wrong.
    pub fn item(param: &'static str, item: impl fmt::Display, problem: ParamProblem) -> Self {
        Self {
            param,
            faulty: Faulty::Item(item.to_string()),
            problem,
        }
    }

    /// `param` as a whole is wrong.
    pub fn whole(param: &'static str, problem: ParamProblem) -> Self {
        Self {
            param,
            faulty: Faulty::Whole,
            problem,
        }
    }

    /// The message with every parameter it names shown as `name` shows
    /// it (the command line: `--t-max`; Python: `t_max`): `NAME = VALUE:
    /// problem` for a value, `NAME: ITEM is problem` for an item of a
    /// list, `NAME: problem` for the parameter as a whole.
    pub fn message_with(&self, name: impl Fn(&'static str) -> String) -> String {
        if let ParamProblem::TooManySteps {
            t_max_s,
            dt_s,
            steps,
            max,
        } = self.problem
        {
            let (t_max, dt) = (name("t_max"), name("dt"));
            return format!(
                "{t_max} {t_max_s} / {dt} {dt_s} is {steps:.0} RK4 steps per trajectory, more than the {max:.0} allowed: raise {dt} or lower {t_max}"
            );
        }
        let param = name(self.param);
        match &self.faulty {
            Faulty::Value(value) => format!("{param} = {value}: {}", self.problem),
            Faulty::Item(item) => format!("{param}: {item} is {}", self.problem),
            Faulty::Whole => format!("{param}: {}", self.problem),
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message_with(|param| param.to_owned()))
    }
}

impl std::error::Error for ParamError {}

/// `value` when it is finite and from `min` to `max`; else the error of
/// parameter `param`, saying `problem`.
pub(crate) fn within(
    param: &'static str,
    value: f64,
    min: f64,
    max: f64,
    problem: ParamProblem,
) -> Result<f64, ParamError> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(ParamError::value(param, value, problem))
    }
}

/// `value` when it is in `min..=max`; else `param`'s error.
pub(crate) fn count(
    param: &'static str,
    value: usize,
    min: usize,
    max: usize,
) -> Result<usize, ParamError> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(ParamError::value(
            param,
            value,
            ParamProblem::Count { min, max },
        ))
    }
}

/// An error unless `items` has from one (`what`: an item, singular) to
/// `max` items (`whats`: plural).
pub(crate) fn list<T>(
    param: &'static str,
    items: &[T],
    (what, whats): (&'static str, &'static str),
    max: usize,
) -> Result<(), ParamError> {
    if items.is_empty() {
        return Err(ParamError::whole(param, ParamProblem::Empty { what }));
    }
    if items.len() > max {
        return Err(ParamError::whole(
            param,
            ParamProblem::TooMany {
                count: items.len(),
                max,
                what: whats,
            },
        ));
    }
    Ok(())
}

/// An error unless `items` are distinct, naming the first repeat.
pub(crate) fn distinct<T: PartialEq + fmt::Display>(
    param: &'static str,
    items: &[T],
) -> Result<(), ParamError> {
    for (index, item) in items.iter().enumerate() {
        if items[..index].contains(item) {
            return Err(ParamError::whole(
                param,
                ParamProblem::Twice {
                    item: item.to_string(),
                },
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_front_end_names_the_parameter_its_own_way() {
        let flag = |param: &'static str| format!("--{}", param.replace('_', "-"));
        let error = ParamError::value("t_max", 1e300, ParamProblem::Duration { max: 3600.0 });
        assert!(error.to_string().starts_with("t_max = 1000"), "{error}");
        assert!(error.message_with(flag).starts_with("--t-max = "));
        let item = ParamError::item("levels", 1.5, ParamProblem::Level { min: 0.0, max: 1.0 });
        assert_eq!(item.to_string(), "levels: 1.5 is not a level in [0, 1]");
        let steps = ParamError::whole(
            "t_max",
            ParamProblem::TooManySteps {
                t_max_s: 3600.0,
                dt_s: 0.0001,
                steps: 3600.0 / 0.0001,
                max: 1e6,
            },
        );
        assert_eq!(
            steps.message_with(flag),
            "--t-max 3600 / --dt 0.0001 is 36000000 RK4 steps per trajectory, more than the 1000000 allowed: raise --dt or lower --t-max"
        );
    }

    #[test]
    fn lists_need_an_item_at_most_max_and_each_once() {
        let what = ("level", "levels");
        assert!(
            list::<f64>("levels", &[], what, 2)
                .is_err_and(|e| e.to_string() == "levels: no level given")
        );
        assert!(
            list("levels", &[0.0, 0.5, 1.0], what, 2)
                .is_err_and(|e| e.to_string() == "levels: 3 levels given, at most 2 allowed")
        );
        assert!(list("levels", &[0.0, 1.0], what, 2).is_ok());
        assert!(
            distinct("levels", &[0.5, 0.5])
                .is_err_and(|e| e.to_string() == "levels: '0.5' is given twice")
        );
        assert_eq!(
            count("points", 0, 1, 10).unwrap_err().to_string(),
            "points = 0: not a whole number from 1 to 10"
        );
    }
}
