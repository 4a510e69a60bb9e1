//! `plant-bench [--json]`: time one dynamics step (mass matrix, bias forces,
//! solve, integrate) of Jaco2 and of Reacher, and print µs per step.

use std::hint::black_box;
use std::time::Instant;

use clap::Parser;
use nalgebra::SVector;
use plant::{arms, Arm, State};

/// Time one dynamics step of Jaco2 (Euler) and of Reacher (RK4), about a
/// second each, and print µs per step.
#[derive(Parser)]
#[command(name = "plant-bench", version)]
struct Cli {
    /// One JSON object per arm instead of a table.
    #[arg(long)]
    json: bool,
}

fn time_steps<const N: usize>(arm: &Arm<N>, q0: SVector<f64, N>, tau: SVector<f64, N>) -> (f64, u64) {
    let mut s = State::at_rest(q0);
    for _ in 0..10_000 {
        arm.step(&mut s, &tau);
    }
    let mut s = State::at_rest(q0);
    let (mut steps, start) = (0u64, Instant::now());
    while start.elapsed().as_secs_f64() < 1.0 {
        for _ in 0..10_000 {
            arm.step(black_box(&mut s), black_box(&tau));
        }
        steps += 10_000;
        s = State::at_rest(q0); // stay in the workspace
    }
    (start.elapsed().as_secs_f64() * 1e6 / steps as f64, steps)
}

fn main() {
    let json = Cli::parse().json;
    let jaco = arms::jaco2();
    let q0 = SVector::from(arms::JACO_START);
    let hold = jaco.gravity_forces(&q0);
    let reacher = arms::reacher();
    let rows = [
        ("jaco2", "euler", time_steps(&jaco, q0, hold)),
        ("reacher", "rk4", time_steps(&reacher, SVector::from([0.3, -0.5]), SVector::from([20.0, -10.0]))),
    ];
    if !json {
        println!("{:<8} {:<10} {:>12} {:>12}", "arm", "integrator", "µs/step", "steps");
    }
    for (arm, integrator, (us, steps)) in rows {
        if json {
            println!(
                "{}",
                serde_json::json!({ "arm": arm, "integrator": integrator, "us_per_step": us, "steps": steps })
            );
        } else {
            println!("{arm:<8} {integrator:<10} {us:>12.3} {steps:>12}");
        }
    }
}
