//! What every example shares: `--out DIR` and `--seed N`.

use std::path::PathBuf;

/// Parses `--out DIR --seed N` (defaults: `default_out`, seed 1).
pub fn parse_args(default_out: &str) -> Result<(PathBuf, u64), String> {
    let mut out = PathBuf::from(default_out);
    let mut seed = 1;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--out" => out = PathBuf::from(value()?),
            "--seed" => seed = value()?.parse().map_err(|e| format!("--seed: {e}"))?,
            other => return Err(format!("unknown argument `{other}` (use --out DIR --seed N)")),
        }
    }
    Ok((out, seed))
}
