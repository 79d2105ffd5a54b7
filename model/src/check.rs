//! Range checks: the one shape of "out of range" error that every parameter type of the crate
//! uses (the active model's, the FE model's, the stimuli, sounds and the neural stage). Each
//! type's own error enum wraps [`OutOfRange`] with its context ("parameter", "stimulus field"),
//! so a message always names the field, the value and the bound:
//! `` parameter `gain_scale` = 3 is out of range: it must be >= 0 and <= 2 ``.

use std::borrow::Cow;

/// A value outside its bound (or not finite).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` = {} is out of range: it must be {bound}", Shown(*value))]
pub struct OutOfRange {
    /// The field's name as the user writes it (`chamber_height_m`, `segments[12].k_n_per_m3`).
    pub field: Cow<'static, str>,
    /// The offending value (counts and integers as `f64`).
    pub value: f64,
    /// The bound, in words (`finite and > 0`, `> 0 and <= 30000 Hz`).
    pub bound: Cow<'static, str>,
}

/// A value as people write it: `1e-300`, not three hundred zeros.
struct Shown(f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v != 0.0 && v.is_finite() && !(1e-4..1e15).contains(&v.abs()) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v}")
        }
    }
}

impl OutOfRange {
    /// The error for `field` = `value` against `bound`.
    pub fn new(field: impl Into<Cow<'static, str>>, value: f64, bound: impl Into<Cow<'static, str>>) -> Self {
        Self { field: field.into(), value, bound: bound.into() }
    }
}

/// `Ok` when `ok` holds and `value` is finite, else the error naming `field` and `bound`.
pub fn check(field: &'static str, value: f64, ok: bool, bound: &'static str) -> Result<(), OutOfRange> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(OutOfRange::new(field, value, bound))
    }
}

/// `value` finite and within `[lo, hi]`.
pub fn within(field: &'static str, value: f64, lo: f64, hi: f64, bound: &'static str) -> Result<(), OutOfRange> {
    check(field, value, value >= lo && value <= hi, bound)
}

/// `value` finite and `> 0`.
pub fn positive(field: &'static str, value: f64) -> Result<(), OutOfRange> {
    check(field, value, value > 0.0, "finite and > 0")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_field_value_and_bound() {
        let e = positive("dt_s", -1.0).unwrap_err();
        assert_eq!(e.to_string(), "`dt_s` = -1 is out of range: it must be finite and > 0");
        assert!(check("x", f64::NAN, true, "finite").is_err(), "NaN is never in range");
        assert!(check("x", f64::INFINITY, true, "finite").is_err());
        assert!(check("x", 1.0, true, "finite").is_ok());
        assert_eq!(OutOfRange::new(format!("segments[{}].k", 3), 0.0, "> 0").field, "segments[3].k");
        let tiny = check("dt_s", 1e-300, false, "in 1e-8..=1e-3 s").unwrap_err().to_string();
        assert_eq!(tiny, "`dt_s` = 1e-300 is out of range: it must be in 1e-8..=1e-3 s");
        assert!(OutOfRange::new("n", 2f64.powi(62), "").to_string().contains("= 4.611686018427388e18 "));
        assert!(OutOfRange::new("x", 0.5, "").to_string().contains("= 0.5 "));
    }
}
