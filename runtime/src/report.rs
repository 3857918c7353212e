//! Check lines: the uniform report format of every validation and scene check.
//!
//! `check <name> measured=<v> reference=<v> tol=<t> error=<e> wall_s=<w> PASS|FAIL`

use std::fmt;

/// How the error is measured against the tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// `|measured - reference|`
    #[default]
    Absolute,
    /// `|measured - reference| / |reference|`
    Relative,
    /// The measured value must be at most the reference (error = measured - reference).
    AtMost,
    /// The measured value must be at least the reference (error = reference - measured).
    AtLeast,
}

/// One evaluated check.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CheckLine {
    pub name: String,
    pub measured: f64,
    pub reference: f64,
    pub tol: f64,
    pub error: f64,
    pub wall_s: f64,
    pub pass: bool,
    pub kind: ErrorKind,
}

impl CheckLine {
    /// Evaluates `measured` against `reference`. A NaN measurement always fails.
    pub fn new(
        name: &str,
        measured: f64,
        reference: f64,
        tol: f64,
        kind: ErrorKind,
        wall_s: f64,
    ) -> CheckLine {
        let error = match kind {
            ErrorKind::Absolute => (measured - reference).abs(),
            ErrorKind::Relative => (measured - reference).abs() / reference.abs(),
            ErrorKind::AtMost => measured - reference,
            ErrorKind::AtLeast => reference - measured,
        };
        let pass = match kind {
            ErrorKind::Absolute | ErrorKind::Relative => error <= tol,
            ErrorKind::AtMost | ErrorKind::AtLeast => error <= tol,
        } && measured.is_finite();
        CheckLine {
            name: name.to_string(),
            measured,
            reference,
            tol,
            error,
            wall_s,
            pass,
            kind,
        }
    }
}

impl fmt::Display for CheckLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "check {} measured={:.6e} reference={:.6e} tol={:.3e} error={:.3e} wall_s={:.3} {}",
            self.name,
            self.measured,
            self.reference,
            self.tol,
            self.error,
            self.wall_s,
            if self.pass { "PASS" } else { "FAIL" }
        )
    }
}

/// One benchmark figure:
/// `bench <name> n=<particles> steps=<k> threads=<t> wall_s=<w> rate=<particle-steps/s>`
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchLine {
    pub name: String,
    pub n: u64,
    pub steps: u64,
    pub threads: usize,
    pub wall_s: f64,
    /// Extra `key=value` figures printed after the rate (contacts per particle, µs per window).
    pub extra: Vec<(String, String)>,
}

impl BenchLine {
    pub fn rate(&self) -> f64 {
        (self.n * self.steps) as f64 / self.wall_s
    }
}

impl fmt::Display for BenchLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "bench {} n={} steps={} threads={} wall_s={:.4} rate={:.4e}",
            self.name,
            self.n,
            self.steps,
            self.threads,
            self.wall_s,
            self.rate()
        )?;
        for (k, v) in &self.extra {
            write!(f, " {k}={v}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_and_bounds() {
        assert!(CheckLine::new("a", 1.004, 1.0, 5e-3, ErrorKind::Relative, 0.0).pass);
        assert!(!CheckLine::new("a", 1.006, 1.0, 5e-3, ErrorKind::Relative, 0.0).pass);
        assert!(CheckLine::new("a", 0.9, 1.0, 0.0, ErrorKind::AtMost, 0.0).pass);
        assert!(!CheckLine::new("a", 1.1, 1.0, 0.0, ErrorKind::AtMost, 0.0).pass);
        assert!(!CheckLine::new("a", f64::NAN, 1.0, 1.0, ErrorKind::Absolute, 0.0).pass);
        let s = CheckLine::new("x", 2.0, 2.0, 1e-3, ErrorKind::Absolute, 0.5).to_string();
        assert!(
            s.starts_with(
                "check x measured=2.000000e0 reference=2.000000e0 tol=1.000e-3 error=0.000e0"
            ),
            "{s}"
        );
        assert!(s.ends_with("PASS"));
    }
}
