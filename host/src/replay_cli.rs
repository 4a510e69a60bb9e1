//! `host plant`: open-loop torque replay through the plant, CSV in, CSV out.

use std::io::Write;
use std::path::Path;

use nalgebra::SVector;
use plant::replay::replay;
use plant::{Arm, State};

use crate::run::HostError;

/// Reads one torque row per line (N numbers, comma-separated; a header
/// line and blank lines are skipped). Errors name the file and line.
pub fn read_torques<const N: usize>(path: &Path) -> Result<Vec<SVector<f64, N>>, HostError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| HostError::Io { path: path.display().to_string(), source })?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || (i == 0 && line.chars().any(|c| c.is_ascii_alphabetic())) {
            continue;
        }
        let values: Result<Vec<f64>, _> = line.split(',').map(|v| v.trim().parse::<f64>()).collect();
        let bad = |why: String| HostError::Ports(format!("{}:{}: {why}", path.display(), i + 1));
        let values = values.map_err(|e| bad(format!("not a number ({e})")))?;
        if values.len() != N {
            return Err(bad(format!("{} torques; this arm has {N} joints", values.len())));
        }
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(bad(format!("torque {v} is not finite")));
        }
        rows.push(SVector::from_iterator(values));
    }
    Ok(rows)
}

/// Replays `torques` from rest at `q0` and writes one row per model step.
pub fn replay_to_csv<const N: usize>(
    arm: &Arm<N>,
    q0: [f64; N],
    torques: &[SVector<f64, N>],
    out: &Path,
) -> Result<usize, HostError> {
    let samples = replay(arm, State::at_rest(SVector::from(q0)), torques);
    let io = |source| HostError::Io { path: out.display().to_string(), source };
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
