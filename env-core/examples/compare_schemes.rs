//! Compare two integration schemes sample by sample over the first seconds of the default walk:
//! where and when do their trajectories part? A development tool for integrator work.
//!
//! `cargo run --release -p env-core --example compare_schemes -- 1.0 0.1e-3 5`
//! (seconds, multirate macro step, substeps) against semi-implicit Euler at 20 µs.

use env_core::sim::{Scheme, SimOptions};
use env_core::{Model, Walker};

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("number"))
        .collect();
    let seconds = args.first().copied().unwrap_or(1.0);
    let step = args.get(1).copied().unwrap_or(0.1e-3);
    let substeps = args.get(2).copied().unwrap_or(5.0) as u32;
    // VPP_PASSIVE=1: muscles off and no fall detection (contact and limits stay on).
    let passive = std::env::var("VPP_PASSIVE").is_ok();
    let run = |mut options: SimOptions| {
        if passive {
            options.subsystems.muscles = false;
            options.fall = env_core::sim::FallCriteria {
                min_hip_height: f64::NEG_INFINITY,
                non_foot_contact: false,
                joint_ranges: false,
            };
        }
        let mut w = Walker::new(Model::default(), options).expect("valid");
        w.advance(seconds);
        w
    };
    let a = run(SimOptions {
        record_interval: Some(1e-3),
        ..SimOptions::fine()
    });
    let scheme = if substeps == 0 {
        Scheme::SemiImplicitEuler
    } else {
        Scheme::Multirate {
            substeps,
            muscle_substeps: 1,
            quiet_substeps: None,
        }
    };
    let b = run(SimOptions {
        scheme,
        step,
        record_interval: Some(1e-3),
        ..SimOptions::default()
    });
    let (ta, tb) = (a.trajectory(), b.trajectory());
    let n = ta.len().min(tb.len());
    println!("t       |dq|max    dgrf_y_L  dgrf_y_R  dcom_vx");
    for i in (0..n).step_by(20) {
        let dq = ta.q[i]
            .iter()
            .zip(&tb.q[i])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        println!(
            "{:.3}  {:.3e}  {:8.2}  {:8.2}  {:.2e}",
            ta.time[i],
            dq,
            tb.grf[i][1] - ta.grf[i][1],
            tb.grf[i][3] - ta.grf[i][3],
            tb.com_vel[i][0] - ta.com_vel[i][0]
        );
    }
    for (e, f) in a.events().iter().zip(b.events()) {
        println!(
            "{:?} td={} {:.4} vs {:.4}",
            e.leg, e.touchdown, e.time, f.time
        );
    }
}
