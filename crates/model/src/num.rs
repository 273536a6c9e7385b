//! How numbers read in messages. An error that quotes a bad value must stay short
//! enough to fit a control reply's fixed error field with its reason: `{}` writes
//! -1e300 as a 301-digit integer, so values far from ordinary magnitudes are shown in
//! exponent form.

use std::fmt;

/// `v` for a message: as `{}` writes it for ordinary magnitudes (1e-6 up to 1e9, and 0),
/// in exponent form otherwise (`-1e300`), and `NaN`, `inf`, `-inf` as such.
pub fn show(v: f64) -> Shown {
    Shown(v)
}

/// See [`show`].
#[derive(Debug, Clone, Copy)]
pub struct Shown(f64);

impl fmt::Display for Shown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if self.0 == 0.0 || !self.0.is_finite() || (1e-6..1e9).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::show;

    #[test]
    fn ordinary_values_read_as_written_and_extremes_in_exponent_form() {
        assert_eq!(show(90000.0).to_string(), "90000");
        assert_eq!(show(2.5).to_string(), "2.5");
        assert_eq!(show(0.0).to_string(), "0");
        assert_eq!(show(-1e300).to_string(), "-1e300");
        assert_eq!(show(1e-9).to_string(), "1e-9");
        assert_eq!(show(f64::NAN).to_string(), "NaN");
        assert_eq!(show(f64::NEG_INFINITY).to_string(), "-inf");
    }
}
