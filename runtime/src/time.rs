//! Simulated time as integer ticks, so that sub-cycles never drift.
//!
//! One tick is 1 fs (1e-15 s); an `i64` holds about 9,200 s of simulated time. Windows, output times
//! and end times are all whole numbers of ticks, so "land exactly on the output time" is an integer
//! comparison, and a window divided into `n` sub-steps is exactly `n` sub-steps.

use serde::{Deserialize, Serialize};

/// Ticks per second of simulated time.
pub const TICKS_PER_SECOND: i64 = 1_000_000_000_000_000;

/// A point in simulated time (or a duration), in ticks of 1 fs.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub struct Time(pub i64);

impl Time {
    pub const ZERO: Time = Time(0);
    /// The largest representable time, used as "no bound".
    pub const MAX: Time = Time(i64::MAX);

    /// Rounds seconds to the nearest tick. Values beyond the representable range saturate.
    pub fn from_secs(s: f64) -> Time {
        let t = (s * TICKS_PER_SECOND as f64).round();
        if t >= i64::MAX as f64 {
            Time::MAX
        } else if t <= i64::MIN as f64 {
            Time(i64::MIN)
        } else {
            Time(t as i64)
        }
    }

    /// Largest representable duration in seconds (about 9,223 s).
    pub fn max_secs() -> f64 {
        i64::MAX as f64 / TICKS_PER_SECOND as f64
    }

    pub fn secs(self) -> f64 {
        self.0 as f64 / TICKS_PER_SECOND as f64
    }

    pub fn ticks(self) -> i64 {
        self.0
    }
}

impl std::ops::Add for Time {
    type Output = Time;
    fn add(self, o: Time) -> Time {
        Time(self.0.saturating_add(o.0))
    }
}

impl std::ops::Sub for Time {
    type Output = Time;
    fn sub(self, o: Time) -> Time {
        Time(self.0 - o.0)
    }
}

impl std::fmt::Display for Time {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.9e} s", self.secs())
    }
}

/// The sub-steps an actor takes to cross a window `[start, end]` with a step no larger than `dt_max`
/// seconds: `n = ceil(window / dt_max)` equal sub-steps (the last one absorbs the tick remainder so
/// the sum is the window exactly).
#[derive(Clone, Copy, Debug)]
pub struct SubSteps {
    start: Time,
    end: Time,
    n: u64,
}

impl SubSteps {
    /// `dt_max` must be positive and finite; a non-positive or NaN step yields an error string
    /// that the caller reports as an instability.
    pub fn new(start: Time, end: Time, dt_max: f64) -> Result<SubSteps, String> {
        if !(dt_max.is_finite() && dt_max > 0.0) {
            return Err(format!(
                "stable step is {dt_max} s (must be positive and finite)"
            ));
        }
        let w = (end - start).0;
        if w <= 0 {
            return Ok(SubSteps { start, end, n: 0 });
        }
        let n = (w as f64 / (dt_max * TICKS_PER_SECOND as f64))
            .ceil()
            .max(1.0);
        if n > 1e12 {
            return Err(format!(
                "window of {:.3e} s would need {n:.3e} sub-steps of {dt_max:.3e} s",
                (end - start).secs()
            ));
        }
        Ok(SubSteps {
            start,
            end,
            n: n as u64,
        })
    }

    pub fn count(&self) -> u64 {
        self.n
    }

    /// Start and end of sub-step `i` (0-based). Boundaries are `start + i*w/n` in integer
    /// arithmetic, so the last sub-step ends exactly on the window's end.
    pub fn bounds(&self, i: u64) -> (Time, Time) {
        let w = (self.end - self.start).0 as i128;
        let a = self.start.0 + (w * i as i128 / self.n as i128) as i64;
        let b = self.start.0 + (w * (i as i128 + 1) / self.n as i128) as i64;
        (Time(a), Time(b))
    }

    /// Iterates `(t0, dt)` in seconds for each sub-step.
    pub fn iter(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        (0..self.n).map(|i| {
            let (a, b) = self.bounds(i);
            (a.secs(), (b - a).secs())
        })
    }
}

/// The next sub-step of an actor whose stable step changes within a window (adaptive
/// sub-cycling, as the SPH actors need): from `now` towards `end` with a step of at most `dt`
/// seconds; when less than two steps remain the remainder is shared equally, so none is tiny,
/// and the last lands exactly on `end`. A function of its arguments alone, so a restored window
/// replays bit for bit. Errors on a non-positive or non-finite `dt`.
pub fn adaptive_substep(now: Time, end: Time, dt: f64) -> Result<Time, String> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(format!("stable step is {dt} s"));
    }
    let step = Time::from_secs(dt).ticks().max(1);
    let left = (end - now).ticks();
    Ok(Time(if left <= step {
        left
    } else if left < 2 * step {
        (left + 1) / 2
    } else {
        step
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_land_exactly_on_window_end() {
        let s = SubSteps::new(Time(0), Time::from_secs(1e-3), 1.5625e-7).unwrap();
        assert_eq!(s.count(), 6400);
        assert_eq!(s.bounds(s.count() - 1).1, Time::from_secs(1e-3));
        let total: i64 = (0..s.count())
            .map(|i| {
                let (a, b) = s.bounds(i);
                (b - a).0
            })
            .sum();
        assert_eq!(total, Time::from_secs(1e-3).0);
    }

    #[test]
    fn uneven_division_rounds_up() {
        let s = SubSteps::new(Time(0), Time(10), 3.0 / TICKS_PER_SECOND as f64).unwrap();
        assert_eq!(s.count(), 4);
        assert_eq!(s.bounds(3).1, Time(10));
    }

    #[test]
    fn bad_step_is_an_error() {
        assert!(SubSteps::new(Time(0), Time(10), 0.0).is_err());
        assert!(SubSteps::new(Time(0), Time(10), f64::NAN).is_err());
    }
}
