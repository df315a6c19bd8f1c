//! Side-by-side table of the integration schemes on the default 20 s walk: real-time factor and
//! the error of speed, step length and stride time against the RK4 reference, all in one run.
//!
//! `cargo run --release -p env-core --example scheme_table`

use env_core::sim::Scheme;
use env_core::{GaitSummary, Model, SimOptions, Walker};

fn walk(options: SimOptions) -> GaitSummary {
    Walker::new(
        Model::default(),
        SimOptions {
            record_interval: None,
            ..options
        },
    )
    .expect("valid")
    .run(20.0)
}

fn main() {
    let reference = walk(SimOptions::reference());
    let rows = [
        (
            "multirate 1 ms / 20, 5 when quiet / 8 (default)",
            SimOptions::default(),
        ),
        (
            "multirate 100 us / 5",
            SimOptions {
                step: 100e-6,
                scheme: Scheme::Multirate {
                    substeps: 5,
                    muscle_substeps: 1,
                    quiet_substeps: None,
                },
                ..SimOptions::default()
            },
        ),
        (
            "multirate 500 us / 25",
            SimOptions {
                step: 500e-6,
                scheme: Scheme::Multirate {
                    substeps: 25,
                    muscle_substeps: 1,
                    quiet_substeps: None,
                },
                ..SimOptions::default()
            },
        ),
        ("semi-implicit Euler 20 us (fine)", SimOptions::fine()),
        (
            "semi-implicit Euler 10 us",
            SimOptions {
                step: 10e-6,
                ..SimOptions::fine()
            },
        ),
    ];

    let err = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{:+.3} %", 100.0 * (a - b) / b),
        _ => "n/a".into(),
    };
    println!("| scheme | fell | speed m/s | step m | stride s | speed err | step err | stride err | x real time |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let fmt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.4}"));
    println!(
        "| RK4 10 us (reference) | {} | {} | {} | {} | - | - | - | {:.2} |",
        reference.fell,
        fmt(reference.speed_mps),
        fmt(reference.step_length_m),
        fmt(reference.stride_time_s),
        reference.realtime_factor
    );
    for (name, options) in rows {
        let s = walk(options);
        println!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {:.2} |",
            s.fell,
            fmt(s.speed_mps),
            fmt(s.step_length_m),
            fmt(s.stride_time_s),
            err(s.speed_mps, reference.speed_mps),
            err(s.step_length_m, reference.step_length_m),
            err(s.stride_time_s, reference.stride_time_s),
            s.realtime_factor
        );
    }
}
