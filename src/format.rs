//! How numbers are spelt for people: one significant-digits formatter
//! ([`NumberStyle::significant`]) and the style of each kind of output — where it switches to
//! scientific notation and how it writes a value that is not finite.
//!
//! Files read back by the harness spell numbers for machines instead (the shortest string
//! that round-trips, in [`crate::output`]).
//!
//! Text in markup (the suite's HTML report and SVG charts, `check`'s JUnit XML) is escaped by
//! one function, [`escape_markup`].

use std::ops::Range;

/// Where numbers switch to scientific notation and how non-finite values read, for one kind
/// of output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct NumberStyle {
    /// Decimal exponents written positionally: a value with 10^e ≤ |v| < 10^(e+1) for `e` in
    /// this range is `19.01`, any other `5.075e5`.
    pub plain: Range<i32>,
    /// NaN.
    pub nan: &'static str,
    /// +∞.
    pub infinity: &'static str,
    /// −∞.
    pub neg_infinity: &'static str,
}

impl NumberStyle {
    /// Text tables (the terminal, a sweep's `report.md`): positional from 1e-3 to below 1e4,
    /// `-` for anything not finite.
    pub(crate) const TABLE: Self = Self { plain: -3..4, nan: "-", infinity: "-", neg_infinity: "-" };
    /// The suite's `leaderboard.md` and `report.html`: positional from 1e-4 to below 1e5,
    /// `—` for NaN, `∞` and `−∞`.
    pub(crate) const LEADERBOARD: Self =
        Self { plain: -4..5, nan: "—", infinity: "∞", neg_infinity: "−∞" };
    /// Labels in figures: positional from 1e-3 to below 1e5, `n/a` for anything not finite.
    pub(crate) const FIGURE: Self = Self { plain: -3..5, nan: "n/a", infinity: "n/a", neg_infinity: "n/a" };

    /// `v` to `digits` significant digits (`0.1465`, `19.01`, `5.075e5` for 4), `0` for zero.
    /// The digits are counted from the decimal exponent of `v` before rounding, so a value that
    /// rounds up to the next power of ten shows one digit more (`10000` for 9999.7).
    pub(crate) fn significant(&self, v: f64, digits: usize) -> String {
        if v.is_nan() {
            return self.nan.into();
        }
        if v.is_infinite() {
            return if v > 0.0 { self.infinity.into() } else { self.neg_infinity.into() };
        }
        if v == 0.0 {
            return "0".into();
        }
        let exponent = v.abs().log10().floor() as i32;
        if self.plain.contains(&exponent) {
            let decimals = (digits as i32 - 1 - exponent).max(0) as usize;
            format!("{v:.decimals$}")
        } else {
            format!("{:.*e}", digits.saturating_sub(1), v)
        }
    }
}

/// A number as an error message shows it: plain for everyday magnitudes, in exponent form for
/// very large or very small ones (`1e300`, not a 301-digit integer).
pub fn number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `n` and `noun`, plural unless `n` is 1: `count(1, "seed")` is `1 seed`, `count(3, "seed")`
/// is `3 seeds`.
pub(crate) fn count(n: usize, noun: &str) -> String {
    if n == 1 { format!("1 {noun}") } else { format!("{n} {noun}s") }
}

/// A plain name: a lowercase letter, then lowercase letters, digits, `-` or `_`; at most 40.
pub(crate) fn is_plain_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_lowercase())
        && s.len() <= 40
        && c.all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '-' || ch == '_')
}

/// What [`escape_markup`] does with line breaks and the other control characters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Controls {
    /// Kept as they are (HTML and SVG text and attribute values).
    Keep,
    /// What an XML 1.0 attribute value can hold: a line break as `&#10;`, the other control
    /// characters but tab dropped (`check`'s JUnit XML).
    XmlAttribute,
}

/// `s` with `&`, `<`, `>`, `"` and `'` escaped for markup text and attribute values (HTML, SVG,
/// XML), and its control characters as `controls` says.
pub(crate) fn escape_markup(s: &str, controls: Controls) -> String {
    let strict = controls == Controls::XmlAttribute;
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' if strict => out.push_str("&#10;"),
            c if strict && (c as u32) < 0x20 && c != '\t' => {}
            c => out.push(c),
        }
    }
    out
}

/// The proleptic Gregorian date (year, month 1–12, day 1–31) `days` days after 1970-01-01
/// (Howard Hinnant's days-to-civil algorithm): the one calendar of the suite's provenance date
/// and the output lock's start time.
pub(crate) fn civil_date(days: i64) -> (i64, i64, i64) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(month <= 2), month, day)
}

#[cfg(test)]
mod tests {
    use super::{Controls, NumberStyle, escape_markup};

    #[test]
    fn markup_escapes_the_five_specials_and_xml_attributes_the_controls() {
        let s = "a<b>&\"c'\nd\re\tf";
        assert_eq!(escape_markup(s, Controls::Keep), "a&lt;b&gt;&amp;&quot;c&apos;\nd\re\tf");
        assert_eq!(escape_markup(s, Controls::XmlAttribute), "a&lt;b&gt;&amp;&quot;c&apos;&#10;de\tf");
    }

    #[test]
    fn significant_digits_in_each_style() {
        let (t, l, f) = (NumberStyle::TABLE, NumberStyle::LEADERBOARD, NumberStyle::FIGURE);
        assert_eq!(t.significant(0.146_549, 4), "0.1465");
        assert_eq!(t.significant(19.0123, 4), "19.01");
        assert_eq!(t.significant(507_512.0, 4), "5.075e5");
        assert_eq!(t.significant(12_346.0, 4), "1.235e4");
        assert_eq!(l.significant(12_346.0, 3), "12346");
        assert_eq!(f.significant(12_346.0, 4), "12346");
        assert_eq!(t.significant(0.000_25, 4), "2.500e-4");
        assert_eq!(l.significant(0.000_25, 2), "0.00025");
        assert_eq!(f.significant(0.008_968, 2), "0.0090");
        assert_eq!(t.significant(-1.5, 3), "-1.50");
        assert_eq!(t.significant(0.0, 4), "0");
        assert_eq!(t.significant(9999.7, 4), "10000");
        for (style, nan, inf, neg) in [(&t, "-", "-", "-"), (&l, "—", "∞", "−∞"), (&f, "n/a", "n/a", "n/a")]
        {
            assert_eq!(style.significant(f64::NAN, 4), nan);
            assert_eq!(style.significant(f64::INFINITY, 4), inf);
            assert_eq!(style.significant(f64::NEG_INFINITY, 4), neg);
        }
    }
}
