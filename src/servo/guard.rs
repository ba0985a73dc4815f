//! A law behind a guard: a law that panics, returns a twist that is not
//! finite, or takes longer than its time budget is stopped, and what it
//! did is kept for whoever runs it ([`LawFault`]). The benchmark runs every
//! law so, so that one bad law fails its own run and not the benchmark.
//!
//! The budget is on a [`BudgetClock`]: the calling thread's CPU time, the
//! law's own work, for a lockstep run and the benchmark (a law does not
//! fail because another process, a build or another run, had the core, so
//! the outcome does not depend on the machine's load), or the wall clock
//! for a realtime run, where a law that sleeps or waits is as late as one
//! that computes.

use std::borrow::Cow;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use thiserror::Error;

use super::{LawClock, LawCommand, LawHalt, SavedState, ServoLaw};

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
    /// [`SLOW_CALLS`] calls in a row took longer than the budget.
    #[error(
        "the law took {took_ms:.1} ms ({clock}), longer than its budget of {budget_ms:.1} ms, {SLOW_CALLS} calls in a row"
    )]
    TooSlow {
        /// The clock the budget is on.
        clock: BudgetClock,
        /// How long the call took, ms.
        took_ms: f64,
        /// The budget, ms.
        budget_ms: f64,
    },
}

/// The clock a law's time budget is on (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetClock {
    /// The calling thread's CPU time: what the law computed.
    ThreadCpu,
    /// The wall clock: what the law took, waiting included.
    Wall,
}

impl std::fmt::Display for BudgetClock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BudgetClock::ThreadCpu => "CPU time",
            BudgetClock::Wall => "wall clock",
        })
    }
}

impl BudgetClock {
    /// The clock's reading now.
    fn now(self) -> Duration {
        match self {
            BudgetClock::ThreadCpu => thread_cpu_time(),
            BudgetClock::Wall => wall_time(),
        }
    }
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

    /// Puts `fault` (or none) back, as it was when the guard was saved.
    fn put(&self, fault: Option<LawFault>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = fault;
    }
}

/// What [`GuardedLaw::save`] copies: the law's state, its calls in a row
/// over the budget and its fault.
struct SavedGuard {
    inner: SavedState,
    slow_calls: usize,
    fault: Option<LawFault>,
}

/// A law with a guard ([`GuardedLaw::new`]).
pub struct GuardedLaw<F: ?Sized + 'static, B: ?Sized + 'static> {
    inner: Box<dyn ServoLaw<Features = F, Belief = B>>,
    budget: Duration,
    clock: BudgetClock,
    fault: FaultSlot,
    /// Calls in a row over the budget.
    slow_calls: usize,
}

impl<F: ?Sized + 'static, B: ?Sized + 'static> GuardedLaw<F, B> {
    /// `inner` behind a guard with a time `budget` per call on `clock`;
    /// the cell returned says what the law did wrong, once it has.
    pub fn new(
        inner: Box<dyn ServoLaw<Features = F, Belief = B>>,
        budget: Duration,
        clock: BudgetClock,
    ) -> (Self, FaultSlot) {
        let fault = FaultSlot::default();
        (
            Self {
                inner,
                budget,
                clock,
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

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(SavedGuard {
            inner: self.inner.save()?,
            slow_calls: self.slow_calls,
            fault: self.fault.get(),
        }))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        let Some(saved) = saved.get::<SavedGuard>() else {
            return false;
        };
        if !self.inner.restore(&saved.inner) {
            return false;
        }
        self.slow_calls = saved.slow_calls;
        self.fault.put(saved.fault.clone());
        true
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
        let started = self.clock.now();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            self.inner.command(features, believed, clock)
        }));
        let took = self.clock.now().saturating_sub(started);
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
                clock: self.clock,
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
    wall_time()
}

/// The wall clock, from the first reading in the process.
fn wall_time() -> Duration {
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
                "sleep" => {
                    std::thread::sleep(Duration::from_millis(20));
                    Ok(LawCommand::new(
                        Twist::default(),
                        TwistFrame::EffectorAtOrigin,
                        vec![],
                    ))
                }
                "slow" => {
                    // Busy: CPU time, which a sleep does not use.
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

    fn first_fault(
        script: &'static str,
        budget_clock: BudgetClock,
    ) -> (Result<LawCommand, LawHalt>, Option<LawFault>) {
        let (mut law, fault) = GuardedLaw::new(
            Box::new(Scripted(script)),
            Duration::from_millis(5),
            budget_clock,
        );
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
        for clock in [BudgetClock::ThreadCpu, BudgetClock::Wall] {
            let (result, fault) = first_fault("panic", clock);
            assert!(result.is_err());
            assert_eq!(fault, Some(LawFault::Panicked("boom".to_owned())));
            assert!(matches!(
                first_fault("nan", clock).1,
                Some(LawFault::NotFinite(_))
            ));
            assert!(matches!(
                first_fault("slow", clock).1,
                Some(LawFault::TooSlow { clock: c, .. }) if c == clock
            ));
            let (result, fault) = first_fault("good", clock);
            assert!(result.is_ok() && fault.is_none());
        }
        // A law that sleeps is late on the wall clock, not in CPU time.
        assert!(matches!(
            first_fault("sleep", BudgetClock::Wall).1,
            Some(LawFault::TooSlow { .. })
        ));
        assert_eq!(first_fault("sleep", BudgetClock::ThreadCpu).1, None);
    }
}
