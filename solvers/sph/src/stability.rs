//! The stability check both SPH actors make after every sub-step (part of the shared core).

use crate::neighbors::DomainBox;
use grainflow_runtime::{par::nan_max, ActorError};
use rayon::prelude::*;

/// A sub-step longer than this multiple of the stable step recomputed after it is a CFL breach
/// (reported as `Unstable`). The factors of eq. (5.28) (0.25, 0.125) sit a factor 2-4 inside the
/// actual stability limits of velocity Verlet, so 2 catches a real breach without rejecting the
/// slow drift of the stable step within a window.
pub const CFL_BREACH_FACTOR: f64 = 2.0;

/// After sub-step number `steps` of length `dt`, with `dt_new` the stable step of the new state
/// (NaN when the state is non-finite): a NaN state or a CFL breach is an instability, the
/// runtime's cue to roll the window back. `what` names the state in the message.
pub fn check_step(dt: f64, dt_new: f64, steps: u64, what: &str) -> Result<(), ActorError> {
    if dt_new.is_nan() {
        return Err(ActorError::Unstable(format!(
            "non-finite {what} state after step {steps} (Δt = {dt:.3e} s)"
        )));
    }
    if dt > CFL_BREACH_FACTOR * dt_new {
        return Err(ActorError::Unstable(format!(
            "{what} CFL breach: step {dt:.3e} s exceeds {CFL_BREACH_FACTOR} × the stable step {dt_new:.3e} s"
        )));
    }
    Ok(())
}

/// The Verlet-skin test of both SPH actors: whether some particle has moved more than half the
/// `skin` (minimum image) from `x_build`, where the neighbour list was built. A NaN displacement
/// answers false (the list is kept, and [`check_step`] reports the non-finite state); the
/// parallel maximum keeps a NaN whichever operand it arrives in ([`nan_max`]).
pub fn skin_exceeded(bx: &DomainBox, x: &[[f64; 3]], x_build: &[[f64; 3]], skin: f64) -> bool {
    let max2 = x
        .par_iter()
        .zip(x_build.par_iter())
        .with_min_len(4096)
        .map(|(a, b)| {
            let d = bx.separation(a, b);
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        })
        .reduce(|| 0.0, nan_max);
    let lim = 0.5 * skin;
    !max2.is_nan() && max2 >= lim * lim
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The minimum image across a periodic face (a particle that wrapped from 0.98 to 0.01 moved
    /// 0.03, not 0.97) against half the skin, and a NaN in any place — first, last or between —
    /// keeps the list, whichever way the parallel reduction pairs the values (a plain `f64::max`
    /// drops a NaN that arrives second, and the other particles' 0.03 would then rebuild).
    #[test]
    fn skin_test_uses_the_minimum_image_and_a_nan_keeps_the_list() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [1.0; 3],
            periodic: [true, false, false],
        };
        let n = 20_000;
        let x0: Vec<[f64; 3]> = (0..n).map(|i| [0.98, i as f64 * 1e-4, 0.0]).collect();
        let mut x = x0.clone();
        x[7][0] = 0.01;
        x[9][1] += 0.02;
        assert!(skin_exceeded(&bx, &x, &x0, 0.059));
        assert!(!skin_exceeded(&bx, &x, &x0, 0.061));
        for at in [0, 7, n / 2, n - 1] {
            let mut y = x.clone();
            y[at][2] = f64::NAN;
            assert!(!skin_exceeded(&bx, &y, &x0, 0.059), "NaN at {at} lost");
        }
    }
}
