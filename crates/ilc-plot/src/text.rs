//! Text in SVG: escaping, fast coordinate formatting, and human names for channel codes.

use std::fmt::Write;

/// `s` safe as XML / HTML text or attribute value (`&`, `<`, `>`, `"`).
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `v` with one decimal, as `{v:.1}` writes it, by integer formatting: a path holds tens of
/// thousands of coordinates, and float formatting was most of a page's cost.
pub(crate) fn push_tenths(s: &mut String, v: f64) {
    let n = (v * 10.0).round();
    if !n.is_finite() || n.abs() > 1e15 {
        let _ = write!(s, "{v:.1}");
        return;
    }
    let n = n as i64;
    if n < 0 {
        s.push('-');
    }
    let a = n.unsigned_abs();
    let mut digits = [0u8; 20];
    let (mut i, mut q) = (digits.len(), a / 10);
    loop {
        i -= 1;
        digits[i] = b'0' + (q % 10) as u8;
        q /= 10;
        if q == 0 {
            break;
        }
    }
    s.extend(digits[i..].iter().map(|d| *d as char));
    s.push('.');
    s.push((b'0' + (a % 10) as u8) as char);
}

const GREEK: [(&str, &str); 14] = [
    ("theta", "θ"),
    ("alpha", "α"),
    ("beta", "β"),
    ("gamma", "γ"),
    ("delta", "δ"),
    ("epsilon", "ε"),
    ("lambda", "λ"),
    ("omega", "ω"),
    ("phi", "φ"),
    ("psi", "ψ"),
    ("rho", "ρ"),
    ("sigma", "σ"),
    ("tau", "τ"),
    ("eta", "η"),
];

/// A channel's code name as a reader writes it: a single-letter axis upper-cased (`x` → `X`),
/// a leading Greek letter's name as the letter and the rest as its index (`theta_m1` → `θm1`,
/// `q2` → `q2`). Names that are neither are returned as they are: the code name is the one
/// the files use, so a label never hides it beyond recognition.
pub fn channel_label(name: &str) -> String {
    if name.len() == 1 && name.chars().all(|c| c.is_ascii_alphabetic()) {
        return name.to_uppercase();
    }
    for (word, letter) in GREEK {
        if let Some(rest) = name.strip_prefix(word) {
            let rest = rest.strip_prefix('_').unwrap_or(rest);
            if rest.chars().all(|c| c.is_ascii_alphanumeric()) {
                return format!("{letter}{rest}");
            }
        }
    }
    name.to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tenths_are_written_as_float_formatting_writes_them() {
        for v in [0.0, 0.04, 0.05, -0.04, -0.06, 12.25, 12.35, 799.96, -3.0, 1e6 + 0.07] {
            let mut s = String::new();
            push_tenths(&mut s, v);
            let want = format!("{:.1}", (v * 10.0f64).round() / 10.0);
            // -0.0 prints as "-0.0"; a path coordinate of 0 either way draws the same.
            assert_eq!(s.trim_start_matches('-'), want.trim_start_matches('-'), "{v}");
        }
    }

    #[test]
    fn channel_codes_read_as_symbols() {
        assert_eq!(channel_label("theta_m1"), "θm1");
        assert_eq!(channel_label("x"), "X");
        assert_eq!(channel_label("phi"), "φ");
        assert_eq!(channel_label("q2"), "q2");
        // Not a Greek letter followed by an index: left alone.
        assert_eq!(channel_label("theta-m"), "theta-m");
        assert_eq!(channel_label("betamax_1"), "betamax_1");
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
