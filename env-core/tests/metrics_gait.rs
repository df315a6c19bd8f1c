//! Gait metrics of the default walk, the metric callbacks and the step-down protocol (issue 3;
//! docs/metrics.md §2–§4, §6). The `vpp` commands are tested with the binary, in `cli/tests`.

use std::sync::OnceLock;

use env_core::analysis::{
    analyze, gait_events, simulate_with_metrics, stepdown, AnalysisOptions, Episode, GaitMetrics,
    MetricsObserver, StepDownOptions, StrideMetrics, DEFAULT_SKIP_SECONDS,
};
use env_core::metrics::Foot;
use env_core::{Model, SimOptions, Trajectory, Walker};

/// The default model walked for 20 s, recorded at 1 ms, shared by the tests of this file.
fn default_walk() -> &'static Trajectory {
    static WALK: OnceLock<Trajectory> = OnceLock::new();
    WALK.get_or_init(|| {
        let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
        let s = w.run(20.0);
        assert!(!s.fell, "{:?}", s.fall_reason);
        w.trajectory().clone()
    })
}

fn default_metrics() -> &'static GaitMetrics {
    static METRICS: OnceLock<GaitMetrics> = OnceLock::new();
    METRICS.get_or_init(|| {
        analyze(
            default_walk(),
            &Model::default(),
            &AnalysisOptions::default(),
        )
        .unwrap()
    })
}

#[test]
fn default_gait_heel_strikes_alternate_and_each_stance_has_one_touchdown_and_one_liftoff() {
    let e = gait_events(
        default_walk(),
        &Model::default(),
        &AnalysisOptions::default(),
    )
    .unwrap();
    // The first right touchdown from the initial conditions (t ≈ 1.44 s) bounces three times
    // across the 5 % threshold; that is the aperiodic start the analysis skips (docs/model.md
    // §8.5). From the window start on, every check below holds.
    let skip = DEFAULT_SKIP_SECONDS;
    let time = &default_walk().time;
    let hs: Vec<_> = e.heel_strikes().iter().filter(|h| h.time >= skip).collect();
    assert!(hs.len() >= 24, "{} heel strikes in 15 s", hs.len());
    for w in hs.windows(2) {
        assert_ne!(w[0].foot, w[1].foot, "two heel strikes in a row: {w:?}");
    }
    // Every contact but the first of each foot (on the ground at t = 0) starts with a
    // touchdown; every contact but a last one still on at the end ends with a lift-off. Each
    // foot's touchdowns and lift-offs interleave strictly: one of each per stance.
    for foot in [Foot::Left, Foot::Right] {
        let contacts: Vec<_> = e
            .contacts
            .iter()
            .filter(|c| c.foot == foot && time[c.first] >= skip)
            .collect();
        for (k, c) in contacts.iter().enumerate() {
            assert!(c.touchdown_observed, "{c:?}");
            assert!(c.liftoff_observed || k + 1 == contacts.len(), "{c:?}");
            assert!(c.first < c.last, "{c:?}");
        }
        let mut marks: Vec<(usize, bool)> = e
            .touchdowns
            .iter()
            .filter(|t| t.foot == foot && t.time >= skip)
            .map(|t| (t.index, true))
            .chain(
                e.liftoffs
                    .iter()
                    .filter(|t| t.foot == foot && t.time >= skip)
                    .map(|t| (t.index, false)),
            )
            .collect();
        marks.sort();
        for w in marks.windows(2) {
            assert_ne!(
                w[0].1, w[1].1,
                "{foot:?}: two touchdowns or lift-offs in a row {w:?}"
            );
        }
    }
    // Single support alternates between the feet.
    let single: Vec<_> = e
        .single_support
        .iter()
        .filter(|w| w.start_time >= skip)
        .collect();
    assert!(single.len() >= 24, "{} single-support phases", single.len());
    for w in single.windows(2) {
        assert_ne!(w[0].foot, w[1].foot, "{w:?}");
    }
}

#[test]
fn default_gait_metrics_are_finite_and_in_the_papers_range() {
    let m = default_metrics();
    eprintln!(
        "default gait 5-20 s: R² {:.4} (lsq {:.4}, phase mean {:.4}, min {:.4}), IP ({:.4}, {:.4}) m \
         (lsq ({:.4}, {:.4})), CF {:.4}, MoS range {:.5} m, steady {}, {:.4} m/s, step {:.4} m, \
         stride {:.4} s, cadence {:.2}/min, CoT_mech {:.4}, {} heel strikes, {} strides",
        m.r2, m.r2_lsq, m.r2_phase_mean, m.r2_phase_min, m.ip_x_m, m.ip_z_m, m.ip_lsq_x_m,
        m.ip_lsq_z_m, m.collision_fraction, m.mos_range_m, m.steady, m.speed_mps,
        m.step_length_m, m.stride_time_s, m.cadence_spm, m.cot_mech, m.heel_strikes,
        m.strides.len()
    );
    let values = [
        m.r2,
        m.r2_lsq,
        m.ip_x_m,
        m.ip_z_m,
        m.collision_fraction,
        m.mos_range_m,
        m.cot_mech,
    ];
    assert!(values.iter().all(|v| v.is_finite()), "{values:?}");
    assert!(m.mos.iter().all(|s| s.mos.is_finite()), "{:?}", m.mos);
    assert_eq!(m.mos.len(), m.heel_strikes);
    // The paper's default gait has R² 0.83: an IP gait (R² > 0.6) with the IP above the CoM.
    assert!(m.r2 > 0.6 && m.r2 <= 1.0, "pooled R² {}", m.r2);
    assert!(
        m.r2_lsq > 0.6 && m.r2_lsq <= 1.0,
        "pooled least-squares R² {}",
        m.r2_lsq
    );
    assert!(m.ip_z_m > 0.0 && m.ip_z_m < 1.0, "IP height {} m", m.ip_z_m);
    assert!((0.0..=1.0).contains(&m.collision_fraction));
    assert!(m.steady, "MoS range {} m", m.mos_range_m);
    // Speed and step length: the paper's 1.36 m/s and 0.77 m within 3 %; the walker's own
    // kinematic summary gives 1.370 m/s and 0.767 m.
    assert!((m.speed_mps - 1.36).abs() < 0.04, "{}", m.speed_mps);
    assert!(
        (m.step_length_m - 0.77).abs() < 0.025,
        "{}",
        m.step_length_m
    );
    assert!(
        (m.stride_time_s - 1.164).abs() < 0.02,
        "{}",
        m.stride_time_s
    );
    // 5 s to 20 s holds about 12 strides of each foot.
    assert!(m.strides.len() >= 20, "{} strides", m.strides.len());
    for s in &m.strides {
        assert!(
            s.stride.start.time >= 5.0 && s.ip.r2.r2.is_finite(),
            "{s:?}"
        );
        assert!((0.0..=1.0).contains(&s.collision.collision_fraction));
    }
}

#[test]
fn a_later_window_start_analyses_fewer_strides() {
    let late = AnalysisOptions {
        skip_seconds: 12.0,
        ..Default::default()
    };
    let m = analyze(default_walk(), &Model::default(), &late).unwrap();
    assert!(m.strides.len() < default_metrics().strides.len());
    assert!(m.strides.iter().all(|s| s.stride.start.time >= 12.0));
    let none = AnalysisOptions {
        skip_seconds: 25.0,
        ..Default::default()
    };
    let err = analyze(default_walk(), &Model::default(), &none).unwrap_err();
    assert!(err.to_string().contains("strides"), "{err}");
    let bad = AnalysisOptions {
        skip_seconds: f64::NAN,
        ..Default::default()
    };
    let err = analyze(default_walk(), &Model::default(), &bad).unwrap_err();
    assert!(err.to_string().contains("skip_seconds"), "{err}");
}

#[derive(Default)]
struct Recorder {
    strides: Vec<StrideMetrics>,
    errors: usize,
    episodes: Vec<Episode>,
}

impl MetricsObserver for Recorder {
    fn on_stride(&mut self, stride: &StrideMetrics) {
        assert!(self.episodes.is_empty(), "a stride after the episode");
        self.strides.push(stride.clone());
    }
    fn on_stride_error(&mut self, _: &env_core::metrics::MetricsError) {
        self.errors += 1;
    }
    fn on_episode(&mut self, episode: &Episode) {
        self.episodes.push(episode.clone());
    }
}

#[test]
fn the_callback_receives_each_stride_once_as_it_completes_and_the_episode_last() {
    let mut rec = Recorder::default();
    let analysis = AnalysisOptions {
        skip_seconds: 3.0,
        ..Default::default()
    };
    let episode = simulate_with_metrics(
        Model::default(),
        SimOptions::default(),
        &analysis,
        8.0,
        &mut rec,
    )
    .unwrap();
    assert_eq!(rec.episodes, std::slice::from_ref(&episode));
    assert_eq!(rec.errors, 0);
    let metrics = episode.metrics.expect("metrics of an 8 s walk");
    assert!(rec.strides.len() >= 6, "{} strides", rec.strides.len());
    for w in rec.strides.windows(2) {
        assert!(
            w[0].stride.end.index < w[1].stride.end.index,
            "not in order"
        );
    }
    // Strides reported from the growing record equal those of the whole record.
    let mut seen = rec.strides.clone();
    seen.sort_by_key(|s| s.stride.start.index);
    assert_eq!(seen, metrics.strides);

    // A closure is an observer too.
    let mut count = 0;
    let mut on_stride = |_: &StrideMetrics| count += 1;
    let short = simulate_with_metrics(
        Model::default(),
        SimOptions::default(),
        &analysis,
        7.5,
        &mut on_stride,
    )
    .unwrap();
    let strides = short.metrics.map_or(0, |m| m.strides.len());
    assert_eq!(short.metrics_error, None);
    assert!(
        count >= 2 && count == strides,
        "{count} strides seen, {strides} analysed"
    );
    let no_record = SimOptions {
        record_interval: None,
        ..Default::default()
    };
    let err = simulate_with_metrics(Model::default(), no_record, &analysis, 5.0, &mut rec);
    assert!(err.unwrap_err().to_string().contains("record_interval"));
}

#[test]
fn small_step_downs_are_recovered_and_reported_in_height_order() {
    let options = StepDownOptions {
        max_height: 0.02,
        drop_after_s: 6.0,
        walk_on_s: 4.0,
        ..Default::default()
    };
    let report = stepdown(&Model::default(), &SimOptions::default(), &options).unwrap();
    eprintln!("{}", serde_json::to_string(&report).unwrap());
    let heights: Vec<f64> = report.trials.iter().map(|t| t.height_m).collect();
    assert_eq!(heights, [0.01, 0.02]);
    for t in &report.trials {
        let edge = t.edge_time_s.expect("the edge is placed");
        assert!((6.0..7.5).contains(&edge), "{t:?}");
        assert_eq!(t.recovered, t.fall_reason.is_none(), "{t:?}");
        if t.recovered {
            assert!(t.sim_seconds >= edge + 4.0 - 1e-9, "{t:?}");
        }
    }
    // The paper's default model recovers 3 cm (docs/metrics.md §6, §8).
    assert!(report.trials.iter().all(|t| t.recovered), "{report:?}");
    assert_eq!(report.max_recovered_m, 0.02);
    assert_eq!(report.first_failure_m, None);

    let bad = StepDownOptions {
        increment: 0.0,
        ..options
    };
    let err = stepdown(&Model::default(), &SimOptions::default(), &bad).unwrap_err();
    assert!(err.to_string().contains("increment = 0"), "{err}");
}

#[test]
fn a_step_down_too_deep_to_walk_on_is_a_failure_with_a_reason() {
    let options = StepDownOptions {
        max_height: 0.30,
        increment: 0.30,
        drop_after_s: 6.0,
        walk_on_s: 4.0,
        ..Default::default()
    };
    let report = stepdown(&Model::default(), &SimOptions::default(), &options).unwrap();
    let t = &report.trials[0];
    assert!(!t.recovered && t.fall_reason.is_some(), "{t:?}");
    assert_eq!(report.max_recovered_m, 0.0);
    assert_eq!(report.first_failure_m, Some(0.30));
}
