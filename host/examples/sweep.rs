//! A coarse sweep of the spiking controller's host-side settings on Jaco's
//! joint-1 step (Table I's movement): overshoot, rise, 20 %-band settling,
//! final error and peak jerk for each combination. Issue 6 tunes from here.
//!
//! `cargo run --release -p host --example sweep`

use host::run::{embedded_jaco, metrics, run_jaco, ControllerKind, SnnSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let start = plant::arms::JACO_START;
    let mut target = start;
    target[0] += 0.5;
    println!(
        "{:>6} {:>6} {:>7} {:>6} {:>6} {:>9} {:>7} {:>9} {:>9} {:>10}",
        "e_gain", "v_gain", "step", "kp", "kv", "overshoot", "rise", "settle20", "final", "peak jerk"
    );
    for e_gain in [0.2, 0.5] {
        for v_gain in [0.05, 0.2, 0.5] {
            for (kp, kv) in [(400.0, 40.0), (2500.0, 100.0)] {
                let (image, base, mut link) = embedded_jaco()?;
                let cfg = SnnSettings {
                    encoding: host::encode::Encoding { error_gain: e_gain, velocity_gain: v_gain, ..base.encoding },
                    joint_kp: kp,
                    joint_kv: kv,
                    ..base
                };
                let rec = run_jaco(ControllerKind::SnnChip, start, target, 3.0, Some(&mut link), Some((&image, cfg)))?;
                let m = metrics(&rec, 0.001);
                let j = &m.joints[0];
                println!(
                    "{e_gain:>6} {v_gain:>6} {:>7} {kp:>6} {kv:>6} {:>8.1}% {:>7.3} {:>9.3} {:>9.4} {:>10.1}",
                    cfg.angle_step_rad,
                    j.overshoot_pct,
                    j.rise_time_s.unwrap_or(f64::NAN),
                    m.joints_paper_band[0].settling_time_s.unwrap_or(f64::NAN),
                    m.final_error_rad[0],
                    m.end_effector.peak_jerk
                );
            }
        }
    }
    Ok(())
}
