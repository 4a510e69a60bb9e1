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
    let text = std::fs::read_to_string(path)
        .map_err(|source| HostError::Io { path: path.display().to_string(), err: source })?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || (i == 0 && line.chars().any(|c| c.is_ascii_alphabetic())) {
            continue;
        }
        let values: Result<Vec<f64>, _> = line.split(',').map(|v| v.trim().parse::<f64>()).collect();
        let bad = |why: String| HostError::Ports(format!("{}:{}: {why}", path.display(), i + 1));
        let values = values.map_err(|e| bad(format!("not a number ({e})")))?;
        if values.len() != width {
            return Err(bad(wrong_width(values.len())));
        }
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(bad(format!("{v} is not finite")));
        }
        rows.push(values);
    }
    Ok(rows)
}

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
