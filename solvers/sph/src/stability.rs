//! The stability check both SPH actors make after every sub-step (part of the shared core).

use grainflow_runtime::ActorError;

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
