//! Step-response and smoothness metrics (shared/spec/plant.md §5):
//! overshoot, rise time 10–90 %, settling time in a band, peak and
//! integrated squared jerk, log dimensionless jerk and SPARC.

use rustfft::{num_complex::Complex, FftPlanner};
use serde::Serialize;

/// The step response of one signal from `y0` towards `target`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    /// 100 · (peak past the target) / (target − y0), ≥ 0.
    pub overshoot_pct: f64,
    /// From 10 % to 90 % of the change, s (`None` if 90 % is never reached).
    pub rise_time_s: Option<f64>,
    /// From the start until the signal stays within `band` of the change, s.
    pub settling_time_s: Option<f64>,
    /// The band used, as a fraction of the change.
    pub band: f64,
}

/// Step-response metrics of samples `y` at times `t` (the step is at
/// `t[0]`), from `y0` to `target`, with a settling band given as a fraction
/// of |target − y0| (0.02 is the standard; the paper's Table I reads as 0.2).
pub fn step_response(t: &[f64], y: &[f64], y0: f64, target: f64, band: f64) -> StepResponse {
    assert_eq!(t.len(), y.len(), "one time per sample");
    let change = target - y0;
    if change == 0.0 || y.is_empty() {
        return StepResponse { overshoot_pct: 0.0, rise_time_s: Some(0.0), settling_time_s: Some(0.0), band };
    }
    // Progress along the step: 0 at y0, 1 at the target.
    let p: Vec<f64> = y.iter().map(|v| (v - y0) / change).collect();
    let peak = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let overshoot_pct = 100.0 * (peak - 1.0).max(0.0);
    let first = |level: f64| p.iter().position(|&x| x >= level).map(|i| t[i]);
    let rise_time_s = match (first(0.1), first(0.9)) {
        (Some(a), Some(b)) => Some(to_ns(b - a)),
        _ => None,
    };
    // The last sample outside the band; settled from the one after it.
    let settling_time_s = match p.iter().rposition(|&x| (x - 1.0).abs() > band) {
        None => Some(0.0),
        Some(i) if i + 1 < t.len() => Some(to_ns(t[i + 1] - t[0])),
        Some(_) => None,
    };
    StepResponse { overshoot_pct, rise_time_s, settling_time_s, band }
}

/// A duration between samples, rounded to the nanosecond: the sample times
/// are sums of the plant step, and their float error (0.9389999999999878
/// for 939 steps of 1 ms) means nothing.
fn to_ns(seconds: f64) -> f64 {
    (seconds * 1e9).round() / 1e9
}

/// Smoothness of a 3-D path sampled every `dt`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Smoothness {
    /// max ‖d³x/dt³‖, m/s³.
    pub peak_jerk: f64,
    /// ∫ ‖d³x/dt³‖² dt, m²/s⁵.
    pub integrated_squared_jerk: f64,
    /// Log dimensionless jerk of the speed profile.
    pub ldlj: f64,
    /// Spectral arc length of the speed profile.
    pub sparc: f64,
}

/// The Euclidean distance between two points, m.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn diff(x: &[f64], dt: f64) -> Vec<f64> {
    x.windows(2).map(|w| (w[1] - w[0]) / dt).collect()
}

/// Speed, acceleration and jerk magnitudes of positions `x` (one `[x, y, z]`
/// per sample) every `dt`, of a path that starts from rest: the jerk counts
/// the step from rest into the first acceleration (a controller whose
/// torque jumps at the start shows its initial jerk spike, as the paper's
/// PID does). Each series has one value per sample.
pub fn kinematics(x: &[[f64; 3]], dt: f64) -> [Vec<f64>; 3] {
    let from_rest = |k: usize| -> Vec<f64> {
        x.first().map(|p| [p[k]; 3]).into_iter().flatten().chain(x.iter().map(|p| p[k])).collect()
    };
    let axes: Vec<[Vec<f64>; 3]> = (0..3)
        .map(|k| {
            let v = diff(&from_rest(k), dt);
            let a = diff(&v, dt);
            let j = diff(&a, dt);
            // Align each derivative with the samples: the last len(x) values.
            let tail = |d: Vec<f64>| d[d.len().saturating_sub(x.len())..].to_vec();
            [tail(v), tail(a), tail(j)]
        })
        .collect();
    std::array::from_fn(|order| {
        (0..axes[0][order].len()).map(|i| (0..3).map(|k| axes[k][order][i].powi(2)).sum::<f64>().sqrt()).collect()
    })
}

/// Jerk, LDLJ and SPARC of positions `x` every `dt`, a path from rest (see
/// [`kinematics`]).
pub fn smoothness(x: &[[f64; 3]], dt: f64) -> Smoothness {
    let [_, _, jerk] = kinematics(x, dt);
    let speed: Vec<f64> =
        x.windows(2).map(|w| (0..3).map(|k| (w[1][k] - w[0][k]).powi(2)).sum::<f64>().sqrt() / dt).collect();
    let fs = 1.0 / dt;
    Smoothness {
        peak_jerk: jerk.iter().copied().fold(0.0, f64::max),
        integrated_squared_jerk: jerk.iter().map(|j| j * j).sum::<f64>() * dt,
        ldlj: ldlj(&speed, fs),
        sparc: sparc(&speed, fs, 10.0, 0.05, 4),
    }
}

/// Dimensionless jerk of a speed profile (Balasubramanian 2015, velocity
/// form): −(T³ / v_peak²) ∫ (d²v/dt²)² dt, with T = N·dt and the second
/// difference of v over dt² (as `siva82kb/smoothness` computes it).
pub fn dimensionless_jerk(speed: &[f64], fs: f64) -> f64 {
    let dt = 1.0 / fs;
    let peak = speed.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if peak == 0.0 || speed.len() < 3 {
        return 0.0;
    }
    let jerk = diff(&diff(speed, 1.0), 1.0).into_iter().map(|j| j / (dt * dt));
    let t = speed.len() as f64 * dt;
    -(t.powi(3) / (peak * peak)) * jerk.map(|j| j * j).sum::<f64>() * dt
}

/// Log dimensionless jerk: −ln |DLJ|.
pub fn ldlj(speed: &[f64], fs: f64) -> f64 {
    let dlj = dimensionless_jerk(speed, fs);
    if dlj == 0.0 {
        return 0.0;
    }
    -dlj.abs().ln()
}

/// Spectral arc length (Balasubramanian 2015) of a speed profile sampled at
/// `fs`: the arc length of its normalised magnitude spectrum up to the
/// cut-off, where the cut-off is the last frequency below `fc` at which the
/// spectrum is still above `amp_th`; zero-padded to 2^(⌈log₂ N⌉ + `pad`) points.
pub fn sparc(speed: &[f64], fs: f64, fc: f64, amp_th: f64, pad: u32) -> f64 {
    if speed.len() < 2 {
        return 0.0;
    }
    let nfft = 1usize << ((speed.len() as f64).log2().ceil() as u32 + pad);
    let mut buf: Vec<Complex<f64>> = speed.iter().map(|&v| Complex::new(v, 0.0)).collect();
    buf.resize(nfft, Complex::new(0.0, 0.0));
    FftPlanner::new().plan_fft_forward(nfft).process(&mut buf);
    let mag: Vec<f64> = buf.iter().map(|c| c.norm()).collect();
    let max = mag.iter().copied().fold(0.0, f64::max);
    if max == 0.0 {
        return 0.0;
    }
    let df = fs / nfft as f64;
    // Frequencies up to fc, then the span from the first to the last bin above the threshold.
    let sel: Vec<(f64, f64)> = (0..nfft).map(|i| (i as f64 * df, mag[i] / max)).take_while(|&(f, _)| f <= fc).collect();
    let Some(lo) = sel.iter().position(|&(_, m)| m >= amp_th) else { return 0.0 };
    let hi = sel.iter().rposition(|&(_, m)| m >= amp_th).expect("lo exists");
    let span = &sel[lo..=hi];
    let width = span[span.len() - 1].0 - span[0].0;
    if width == 0.0 {
        return 0.0;
    }
    -span.windows(2).map(|w| (((w[1].0 - w[0].0) / width).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt()).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test vector of the reference implementations (spec §5):
    /// speed = exp(−5 t²), t ∈ [−1, 1) in steps of 0.01, fs = 100.
    fn bell() -> Vec<f64> {
        (0..200).map(|i| (-5.0 * (-1.0 + i as f64 * 0.01f64).powi(2)).exp()).collect()
    }

    #[test]
    fn reference_test_vector() {
        let v = bell();
        assert!((sparc(&v, 100.0, 10.0, 0.05, 4) - -1.41403).abs() < 1e-4, "SPARC {}", sparc(&v, 100.0, 10.0, 0.05, 4));
        assert!((dimensionless_jerk(&v, 100.0) - -335.74684).abs() < 1e-4, "DLJ {}", dimensionless_jerk(&v, 100.0));
        assert!((ldlj(&v, 100.0) - -5.81636).abs() < 1e-4, "LDLJ {}", ldlj(&v, 100.0));
    }

    #[test]
    fn step_response_of_a_first_order_lag() {
        // y = 1 − e^(−t/τ): rise 10–90 % = τ ln 9, 2 % settling = τ ln 50, no overshoot.
        let tau = 0.2;
        let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t / tau).exp()).collect();
        let r = step_response(&t, &y, 0.0, 1.0, 0.02);
        assert_eq!(r.overshoot_pct, 0.0);
        assert!((r.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 2e-3);
        assert!((r.settling_time_s.unwrap() - tau * 50f64.ln()).abs() < 2e-3);
        // The paper's 20 % band settles sooner than the rise completes.
        let r20 = step_response(&t, &y, 0.0, 1.0, 0.2);
        assert!((r20.settling_time_s.unwrap() - tau * 5f64.ln()).abs() < 2e-3);
    }

    #[test]
    fn overshoot_of_an_underdamped_response() {
        // ζ = 0.5: overshoot = 100 e^(−ζπ/√(1−ζ²)) ≈ 16.3 %.
        let (zeta, wn) = (0.5f64, 10.0f64);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
            })
            .collect();
        let r = step_response(&t, &y, 0.0, 1.0, 0.02);
        let want = 100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((r.overshoot_pct - want).abs() < 0.05, "{} vs {want}", r.overshoot_pct);
        // Downward steps are measured the same way.
        let down: Vec<f64> = y.iter().map(|v| 2.0 - v).collect();
        assert!((step_response(&t, &down, 2.0, 1.0, 0.02).overshoot_pct - want).abs() < 0.05);
    }

    #[test]
    fn the_jerk_counts_the_start_from_rest() {
        // x = t²/2 from rest: the acceleration jumps from 0 to 1 at t = 0.
        // Sampled, the jump spreads over two differences of 0.5/dt each;
        // without the rest before t = 0 the peak would be 0.
        let dt = 1e-3;
        let x: Vec<[f64; 3]> = (0..=100).map(|i| [0.5 * (i as f64 * dt).powi(2), 0.0, 0.0]).collect();
        let s = smoothness(&x, dt);
        assert!((s.peak_jerk - 0.5 / dt).abs() < 1e-6, "{}", s.peak_jerk);
    }

    #[test]
    fn jerk_of_a_cubic_path() {
        // x = t³: jerk is 6 everywhere; ISJ over 1 s is 36.
        let dt = 1e-3;
        let x: Vec<[f64; 3]> = (0..=1000).map(|i| [(i as f64 * dt).powi(3), 0.0, 0.0]).collect();
        let s = smoothness(&x, dt);
        assert!((s.peak_jerk - 6.0).abs() < 1e-3, "{}", s.peak_jerk);
        assert!((s.integrated_squared_jerk - 36.0).abs() < 0.1, "{}", s.integrated_squared_jerk);
    }
}
