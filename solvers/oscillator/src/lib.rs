//! Harmonic-oscillator actors with analytic solutions, used to prove the runtime
