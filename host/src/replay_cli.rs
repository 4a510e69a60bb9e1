//! `host plant`: open-loop torque replay through the plant, CSV in, CSV out.

use std::io::Write;
use std::path::Path;

use nalgebra::SVector;
use plant::replay::replay;
use plant::{Arm, State};

use crate::run::HostError;

/// Reads rows of `width` comma-separated finite numbers, skipping blank
/// lines and a header line. Errors name the file and line; `wrong_width`
/// words the error for a row of another length.
pub fn read_rows(path: &Path, width: usize, wrong_width: impl Fn(usize) -> String) -> Result<Vec<Vec<f64>>, HostError> {
    let text = chip::files::read_text_bounded(path, MAX_ROWS_BYTES, "a row file")
        .map_err(|err| HostError::Io { path: path.display().to_string(), err })?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        // A header names its columns: every field starts with a letter and
        // none is a number (so `nan,inf` is a row, and refused below).
        let header = i == 0
            && line.split(',').all(|f| {
                let f = f.trim();
                f.starts_with(|c: char| c.is_ascii_alphabetic()) && f.parse::<f64>().is_err()
            });
        if line.is_empty() || header {
            continue;
        }
        let bad = |why: String| HostError::Ports(format!("{}:{}: {why}", path.display(), i + 1));
        let fields = line.split(',').count();
        if fields != width {
            return Err(bad(wrong_width(fields)));
        }
        let mut values = Vec::with_capacity(width);
        for f in line.split(',').map(str::trim) {
            // Decimal notation only: Rust would also read "inf" and "nan".
            let decimal = !f.is_empty() && f.chars().all(|c| c.is_ascii_digit() || "+-.eE".contains(c));
            match f.parse::<f64>() {
                Ok(v) if decimal && v.is_finite() && v.abs() <= MAX_VALUE => values.push(v),
                Ok(v) if decimal && v.is_finite() => return Err(bad(format!("{f} is beyond ±{MAX_VALUE}"))),
                _ => return Err(bad(format!("'{f}' is not a finite decimal number"))),
            }
        }
        rows.push(values);
    }
    Ok(rows)
}

/// Largest row file read, bytes.
pub const MAX_ROWS_BYTES: u64 = 256 << 20;
/// Largest magnitude of a number in a row file (torques in N·m, times in s, angles in rad).
pub const MAX_VALUE: f64 = 1e6;

/// Reads one torque row of N joint torques per line (see [`read_rows`]).
pub fn read_torques<const N: usize>(path: &Path) -> Result<Vec<SVector<f64, N>>, HostError> {
    let rows = read_rows(path, N, |n| format!("{n} torques; this arm has {N} joints"))?;
    Ok(rows.into_iter().map(SVector::from_iterator).collect())
}

/// Replays `torques` from rest at `q0` and writes one row per model step.
pub fn replay_to_csv<const N: usize>(
    arm: &Arm<N>,
    q0: [f64; N],
    torques: &[SVector<f64, N>],
    out: &Path,
) -> Result<usize, HostError> {
    let samples = replay(arm, State::at_rest(SVector::from(q0)), torques);
    if let Some(k) = samples.iter().position(|s| s.q.iter().chain(&s.qd).any(|x| !x.is_finite())) {
        return Err(HostError::Unstable(format!(
            "the arm's state is no longer finite after torque row {k} of {}: nothing written to {}",
            torques.len(),
            out.display()
        )));
    }
    let io = |source| HostError::Io { path: out.display().to_string(), err: source };
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).map_err(io)?);
    let mut header = vec!["t".to_string()];
    header.extend((1..=N).map(|j| format!("q{j}")));
    header.extend((1..=N).map(|j| format!("qd{j}")));
    header.extend(["ee_x", "ee_y", "ee_z"].map(String::from));
    writeln!(f, "{}", header.join(",")).map_err(io)?;
    for s in &samples {
        let mut row = vec![format!("{:.6}", s.t)];
        row.extend(s.q.iter().chain(&s.qd).chain(&s.ee).map(|v| format!("{v:.9}")));
        writeln!(f, "{}", row.join(",")).map_err(io)?;
    }
    f.flush().map_err(io)?;
    Ok(samples.len())
}
