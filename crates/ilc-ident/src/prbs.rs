//! Pseudo-random binary sequences.

use crate::IdentError;

/// Feedback taps (1-based bit positions) of maximum-length Fibonacci LFSRs, by register length.
const TAPS: [(u32, &[u32]); 15] = [
    (2, &[2, 1]),
    (3, &[3, 2]),
    (4, &[4, 3]),
    (5, &[5, 3]),
    (6, &[6, 5]),
    (7, &[7, 6]),
    (8, &[8, 6, 5, 4]),
    (9, &[9, 5]),
    (10, &[10, 7]),
    (11, &[11, 9]),
    (12, &[12, 11, 10, 4]),
    (13, &[13, 12, 11, 8]),
    (14, &[14, 13, 12, 2]),
    (15, &[15, 14]),
    (16, &[16, 15, 13, 4]),
];

/// One period of a maximum-length PRBS of register length `bits` (2..=16, period `2^bits − 1`),
/// each bit held for `hold` samples, values `±amplitude`. `seed` picks the (non-zero) initial
/// register, so different seeds give shifted copies of the same sequence.
///
/// Holding a bit for `hold` samples moves the excitation's power below `fs / (2·hold)`: choose
/// `hold` so that band covers the loop bandwidth of interest.
pub fn prbs(bits: u32, hold: usize, amplitude: f64, seed: u64) -> Result<Vec<f64>, IdentError> {
    let taps = TAPS
        .iter()
        .find(|(b, _)| *b == bits)
        .map(|(_, t)| *t)
        .ok_or_else(|| IdentError::Parameter(format!("PRBS register length {bits} must be in 2..=16")))?;
    if hold == 0 || !(amplitude.is_finite() && amplitude > 0.0) {
        return Err(IdentError::Parameter(format!(
            "PRBS hold {hold} must be >= 1 and amplitude {amplitude} positive"
        )));
    }
    let mask = (1u32 << bits) - 1;
    let mut state = (seed as u32 ^ (seed >> 32) as u32) & mask;
    if state == 0 {
        state = 1;
    }
    let period = mask as usize;
    let mut out = Vec::with_capacity(period * hold);
    for _ in 0..period {
        let bit = taps.iter().fold(0, |acc, t| acc ^ (state >> (t - 1)) & 1);
        let v = if state & 1 == 1 { amplitude } else { -amplitude };
        out.extend(std::iter::repeat_n(v, hold));
        state = ((state << 1) | bit) & mask;
    }
    Ok(out)
}
