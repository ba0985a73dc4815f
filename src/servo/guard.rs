//! A law behind a guard: a law that panics, returns a twist that is not
//! finite, or takes longer than its time budget is stopped, and what it
//! did is kept for whoever runs it ([`LawFault`]). The benchmark runs every
//! law so, so that one bad law fails its own run and not the benchmark.
//!
//! The budget is on the calling thread's CPU time, the law's own work, not
//! on the wall clock: a law does not fail because another process (a
//! build, another run) had the core, so a lockstep run's outcome does not
//! depend on the machine's load.

use std::borrow::Cow;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use thiserror::Error;

use super::{LawClock, LawCommand, LawHalt, ServoLaw};

/// What a guarded law did wrong. After the first fault the law is not
/// called again: every later call halts with the fault.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum LawFault {
    /// It panicked (a Rust law) or raised (a Python law behind a binding
    /// that panics on an exception).
    #[error("the law panicked: {0}")]
    Panicked(String),
    /// It returned a twist with a NaN or infinite component.
    #[error("the law returned a twist that is not finite: {0:?}")]
    NotFinite([f64; 6]),
    /// One call took longer than the budget.
    #[error(
        "the law took {took_ms:.1} ms, longer than its budget of {budget_ms:.1} ms (the camera period)"
    )]
    TooSlow {
        /// How long the call took, ms.
        took_ms: f64,
        /// The budget, ms.
        budget_ms: f64,
    },
}

/// How many calls in a row must overrun the budget to make a fault: a law
/// that is slow is slow every call, while one slow call can be a first
/// call's setup.
pub const SLOW_CALLS: usize = 3;

/// Where a guard keeps the fault of its law, shared with whoever runs it.
#[derive(Clone, Debug, Default)]
pub struct FaultSlot(Arc<Mutex<Option<LawFault>>>);

impl FaultSlot {
    /// The law's first fault, if any.
    pub fn get(&self) -> Option<LawFault> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn set(&self, fault: LawFault) {
        let mut slot = self.0.lock().unwrap_or_else(|e| e.into_inner());
        slot.get_or_insert(fault);
    }
}

/// A law with a guard ([`GuardedLaw::new`]).
pub struct GuardedLaw<F: ?Sized + 'static, B: ?Sized + 'static> {
    inner: Box<dyn ServoLaw<Features = F, Belief = B>>,
    budget: Duration,
    fault: FaultSlot,
    /// Calls in a row over the budget.
    slow_calls: usize,
}

impl<F: ?Sized + 'static, B: ?Sized + 'static> GuardedLaw<F, B> {
    /// `inner` behind a guard with a time `budget` per call; the cell
    /// returned says what the law did wrong, once it has.
    pub fn new(
        inner: Box<dyn ServoLaw<Features = F, Belief = B>>,
        budget: Duration,
    ) -> (Self, FaultSlot) {
        let fault = FaultSlot::default();
        (
            Self {
                inner,
                budget,
                fault: fault.clone(),
                slow_calls: 0,
            },
            fault,
        )
    }
}

impl<F: ?Sized + 'static, B: ?Sized + 'static> ServoLaw for GuardedLaw<F, B> {
    type Features = F;
    type Belief = B;

    fn name(&self) -> Cow<'static, str> {
        self.inner.name()
    }

    fn command(
        &mut self,
        features: &F,
        believed: &B,
        clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        if let Some(fault) = self.fault.get() {
            return Err(LawHalt::custom(fault));
        }
        let started = thread_cpu_time();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            self.inner.command(features, believed, clock)
        }));
        let took = thread_cpu_time().saturating_sub(started);
        let fault = match &outcome {
            Err(panic) => Some(LawFault::Panicked(panic_message(panic.as_ref()))),
            Ok(Ok(command)) => {
                let twist = command.twist.twist.to_vector6();
                if twist.iter().all(|v| v.is_finite()) {
                    None
                } else {
                    Some(LawFault::NotFinite(twist.into()))
                }
            }
            Ok(Err(_)) => None,
        }
        .or_else(|| {
            self.slow_calls = if took > self.budget {
                self.slow_calls + 1
            } else {
                0
            };
            (self.slow_calls >= SLOW_CALLS).then_some(LawFault::TooSlow {
                took_ms: took.as_secs_f64() * 1e3,
                budget_ms: self.budget.as_secs_f64() * 1e3,
            })
        });
        if let Some(fault) = fault {
            self.fault.set(fault.clone());
            return Err(LawHalt::custom(fault));
        }
        outcome.unwrap_or_else(|_| unreachable!("a panic is a fault"))
    }
}

/// The CPU time the calling thread has used (the wall clock where the
/// platform has no per-thread clock).
fn thread_cpu_time() -> Duration {
    #[cfg(unix)]
    {
        let mut now = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec through a valid pointer.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut now) } == 0 {
            return Duration::new(now.tv_sec as u64, now.tv_nsec as u32);
        }
    }
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    START.get_or_init(Instant::now).elapsed()
}

/// The message of a panic's payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Twist;
    use crate::servo::TwistFrame;

    /// A law that does what it is told: panic, NaN, sleep or command.
    struct Scripted(&'static str);

    impl ServoLaw for Scripted {
        type Features = ();
        type Belief = ();
        fn command(&mut self, _: &(), _: &(), _: LawClock) -> Result<LawCommand, LawHalt> {
            match self.0 {
                "panic" => panic!("boom"),
                "nan" => Ok(LawCommand::new(
                    Twist::linear(nalgebra::Vector3::new(f64::NAN, 0.0, 0.0)),
                    TwistFrame::EffectorAtOrigin,
                    vec![],
                )),
                "slow" => {
                    // Busy: the budget is on CPU time, which a sleep does
                    // not use.
                    let until = Instant::now() + Duration::from_millis(20);
                    while Instant::now() < until {
                        std::hint::spin_loop();
                    }
                    Ok(LawCommand::new(
                        Twist::default(),
                        TwistFrame::EffectorAtOrigin,
                        vec![],
                    ))
                }
                _ => Ok(LawCommand::new(
                    Twist::default(),
                    TwistFrame::EffectorAtOrigin,
                    vec![],
                )),
            }
        }
    }

    fn first_fault(script: &'static str) -> (Result<LawCommand, LawHalt>, Option<LawFault>) {
        let (mut law, fault) =
            GuardedLaw::new(Box::new(Scripted(script)), Duration::from_millis(5));
        let clock = LawClock {
            t_s: 0.0,
            dt_s: 0.03,
        };
        let mut first = law.command(&(), &(), clock);
        for _ in 1..SLOW_CALLS {
            if fault.get().is_none() {
                first = law.command(&(), &(), clock);
            }
        }
        // After a fault the law halts at once, without being called.
        if fault.get().is_some() {
            assert!(law.command(&(), &(), clock).is_err());
        }
        (first, fault.get())
    }

    #[test]
    fn a_panic_a_nan_and_a_slow_call_are_faults_and_a_good_law_is_not() {
        let (result, fault) = first_fault("panic");
        assert!(result.is_err());
        assert_eq!(fault, Some(LawFault::Panicked("boom".to_owned())));
        assert!(matches!(first_fault("nan").1, Some(LawFault::NotFinite(_))));
        assert!(matches!(
            first_fault("slow").1,
            Some(LawFault::TooSlow { .. })
        ));
        let (result, fault) = first_fault("good");
        assert!(result.is_ok() && fault.is_none());
    }
}
