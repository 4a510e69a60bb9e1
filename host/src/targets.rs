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

/// Reacher's joints for end-effector position (x, y), nearest `from`: of
/// the closed form's two elbows, the one the joints reach with the least
/// travel, its shoulder angle taken within π of `from`'s (the shoulder
/// turns without limit, so every 2π-equivalent angle is the same pose) and
/// kept within the two turns either way that a target may ask for.
pub fn reacher_ik(x: [f64; 3], from: [f64; 2]) -> Result<[f64; 2], HostError> {
    use std::f64::consts::{PI, TAU};
    let sols = plant::ik::reacher_ik(x[0], x[1])
        .map_err(|e| HostError::Target(format!("end-effector target ({:.3}, {:.3}): {e}", x[0], x[1])))?;
    let near = |q: &nalgebra::Vector2<f64>| {
        let q1 = q[0] - TAU * ((q[0] - from[0] + PI) / TAU).floor();
        [q1 - TAU * (q1 / (2.0 * TAU)).trunc(), q[1]]
    };
    let travel = |q: &[f64; 2]| (q[0] - from[0]).hypot(q[1] - from[1]);
    let best = sols.iter().map(near).min_by(|a, b| travel(a).total_cmp(&travel(b)));
    Ok(best.expect("plant::ik::reacher_ik returns a solution or an error"))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reacher_ik_takes_the_solution_nearest_the_joints() {
        let arm = plant::arms::reacher();
        let x = [-0.12, -0.08, 0.01];
        let sols = plant::ik::reacher_ik(x[0], x[1]).unwrap();
        assert_eq!(sols.len(), 2, "a point inside the annulus has both elbows");
        for from in [[0.0, 0.0], [3.0, 1.0], [-3.0, -1.0], [7.0, 0.5], [-9.0, -2.5], [12.0, 0.0]] {
            let q = reacher_ik(x, from).unwrap();
            let reached = arm.ee_pos(&q.into());
            assert!((reached.x - x[0]).hypot(reached.y - x[1]) < 1e-12, "{from:?}: {q:?} misses the point");
            assert!(
                (q[0] - from[0]).abs() <= std::f64::consts::PI + 1e-12,
                "{from:?}: the shoulder turns the long way"
            );
            // No other solution, at any turn of the shoulder, is nearer.
            let travel = |q: [f64; 2]| (q[0] - from[0]).hypot(q[1] - from[1]);
            for s in &sols {
                for turns in -3..=3 {
                    let other = [s[0] + std::f64::consts::TAU * f64::from(turns), s[1]];
                    if other[0].abs() > 2.0 * std::f64::consts::TAU {
                        continue;
                    }
                    assert!(travel(q) <= travel(other) + 1e-12, "{from:?}: {q:?} is further than {other:?}");
                }
            }
        }
        // A target never asks for more than two turns of the shoulder.
        let mut from = [0.0, 0.0];
        for k in 0..200 {
            let a = 0.7 * f64::from(k);
            from = reacher_ik([0.15 * a.cos(), 0.15 * a.sin(), 0.01], from).unwrap();
            assert!(from[0].abs() <= 2.0 * std::f64::consts::TAU, "{k}: {from:?}");
        }
        // Each elbow is nearest from somewhere.
        let elbows: std::collections::BTreeSet<bool> =
            [[0.0, 2.5], [0.0, -2.5]].iter().map(|&from| reacher_ik(x, from).unwrap()[1] > 0.0).collect();
        assert_eq!(elbows.len(), 2);
    }
}
