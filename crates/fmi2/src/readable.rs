//! [`readable`]: numbers in messages as a person reads them.

/// `v` for a message: as Rust prints it between 1e-4 and 1e9 in magnitude (and zero), in
/// exponent form otherwise, so that 1e308 is `1e308`, not 309 digits.
pub fn readable(v: f64) -> Readable {
    Readable(v)
}

/// A number that displays as [`readable`] describes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readable(pub f64);

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        let a = v.abs();
        if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&a) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_and_small_numbers_use_exponents() {
        assert_eq!(readable(1e308).to_string(), "1e308");
        assert_eq!(readable(-2.5e-7).to_string(), "-2.5e-7");
        assert_eq!(readable(0.4).to_string(), "0.4");
        assert_eq!(readable(123456.0).to_string(), "123456");
        assert_eq!(readable(0.0).to_string(), "0");
        assert_eq!(readable(f64::NAN).to_string(), "NaN");
    }
}
