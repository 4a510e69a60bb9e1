//! Where the arms are sent: end-effector points through each arm's IK, and
//! seeded random reachable points, as schedules of joint targets.

use chip::networks::SplitMix;

use crate::run::{HostError, Schedule};

/// A number in [−1, 1) from the seeded generator.
pub fn unit(rng: &mut SplitMix) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Jaco2's joints for end-effector position `x`, from `from` (DLS IK).
pub fn jaco_ik(x: [f64; 3], from: [f64; 6]) -> Result<[f64; 6], HostError> {
    let arm = plant::arms::jaco2();
    plant::ik::dls_ik(&arm, &x.into(), &from.into(), &plant::ik::DlsConfig::default())
        .map(Into::into)
        .map_err(|e| HostError::Target(format!("end-effector target ({:.3}, {:.3}, {:.3}): {e}", x[0], x[1], x[2])))
}

/// Reacher's joints for end-effector position (x, y) (closed form, first elbow).
pub fn reacher_ik(x: [f64; 3]) -> Result<[f64; 2], HostError> {
    let sols = plant::ik::reacher_ik(x[0], x[1])
        .map_err(|e| HostError::Target(format!("end-effector target ({:.3}, {:.3}): {e}", x[0], x[1])))?;
    Ok([sols[0][0], sols[0][1]])
}

/// A random reachable Jaco2 point: the end effector of the start pose with
/// every joint moved by up to ±0.5 rad.
pub fn jaco_random_point(rng: &mut SplitMix) -> [f64; 3] {
    let start = plant::arms::JACO_START;
    let pose: [f64; 6] = std::array::from_fn(|j| start[j] + 0.5 * unit(rng));
    let x = plant::arms::jaco2().ee_pos(&pose.into());
    [x.x, x.y, x.z]
}

/// A random Reacher point inside the reachable annulus, away from its edges.
pub fn reacher_random_point(rng: &mut SplitMix) -> [f64; 3] {
    let (r, a) = (0.06 + 0.12 * (0.5 + 0.5 * unit(rng)), std::f64::consts::PI * unit(rng));
    [r * a.cos(), r * a.sin(), 0.01]
}

/// End-effector points, one every `interval` seconds from t = 0, solved by
/// `ik` from the previous solution (the first from `start`).
pub fn through_ik<const N: usize>(
    points: &[[f64; 3]],
    interval: f64,
    start: [f64; N],
    ik: impl Fn([f64; 3], [f64; N]) -> Result<[f64; N], HostError>,
) -> Result<Schedule<N>, HostError> {
    let (mut out, mut from) = (Vec::with_capacity(points.len()), start);
    for (k, &x) in points.iter().enumerate() {
        let q = ik(x, from)?;
        out.push((k as f64 * interval, q));
        from = q;
    }
    Ok(out)
}

/// `n` seeded random points from `point`.
pub fn random_points(n: usize, seed: u64, point: impl Fn(&mut SplitMix) -> [f64; 3]) -> Vec<[f64; 3]> {
    let mut rng = SplitMix(seed);
    (0..n).map(|_| point(&mut rng)).collect()
}
