//! The RL environment: spec validation, action modes, observation layout, reward terms,
//! termination/truncation, seeding, batching and autoreset.

use env_core::analysis::{analyze, AnalysisOptions};
use env_core::env::{
    obs_names, ActionMode, AutoresetMode, BatchEnv, EndReason, Env, EnvSpec, ResetNoise,
    RewardTerm, SpecError, ValidSpec, OBS_BASE,
};
use env_core::{SimOptions, Walker};

fn spec(f: impl FnOnce(&mut EnvSpec)) -> ValidSpec {
    let mut s = EnvSpec::default();
    f(&mut s);
    s.validate().unwrap()
}

fn quiet() -> ResetNoise {
    ResetNoise {
        speed: 0.0,
        joint_angle: 0.0,
    }
}

#[test]
fn default_spec_is_valid_and_documents_its_layout() {
    let v = EnvSpec::default().validate().unwrap();
    assert_eq!(v.action_dim(), 14);
    assert_eq!(v.obs_dim(), OBS_BASE);
    assert_eq!(v.substeps, (0.01 / v.spec.sim.step).round() as u64);
    assert_eq!(v.max_steps, 2000);
    assert_eq!(obs_names(false).len(), OBS_BASE);
    assert_eq!(
        obs_names(true).len(),
        spec(|s| s.delayed_observation = true).obs_dim()
    );
    let r = spec(|s| s.action_mode = ActionMode::Reflex);
    assert_eq!(r.action_dim(), 12);
}

#[test]
fn bad_options_are_rejected_quoting_the_value() {
    let e = EnvSpec::from_json(r#"{"residual_scal": 0.5}"#).unwrap_err();
    assert!(e.to_string().contains("residual_scal"), "{e}");
    let e = EnvSpec::from_json(r#"{"action_mode": "torque"}"#).unwrap_err();
    assert!(e.to_string().contains("torque"), "{e}");
    for (json, needle) in [
        (r#"{"dt_ctrl": 0.01001}"#, "0.01001"),
        (r#"{"dt_ctrl": -1}"#, "-1"),
        (r#"{"residual_scale": 2}"#, "2"),
        (r#"{"reflex_params": ["g_sol", "nope"]}"#, "nope"),
        (r#"{"reflex_params": ["g_sol", "g_sol"]}"#, "twice"),
        (
            r#"{"reflex_params": ["g_sol"], "reflex_bounds": [[5, 6]]}"#,
            "g_sol",
        ),
        (r#"{"reset_noise": {"speed": 3}}"#, "3"),
        (r#"{"model": {"reflex": {"g_sol": 99}}}"#, "99"),
    ] {
        let e = EnvSpec::from_json(json)
            .and_then(|s| s.validate().map(|_| ()))
            .unwrap_err();
        assert!(e.to_string().contains(needle), "{json}: {e}");
    }
}

#[test]
fn json_round_trips() {
    let s = EnvSpec {
        action_mode: ActionMode::Stimulation,
        target_speed: 1.0,
        ..EnvSpec::default()
    };
    assert_eq!(EnvSpec::from_json(&s.to_json()).unwrap(), s);
}

/// With a zero residual (and zero noise) the env is exactly the reflex walker.
#[test]
fn zero_residual_and_default_reflex_actions_are_the_reflex_walker() {
    let opts = SimOptions {
        record_interval: None,
        ..SimOptions::default()
    };
    let mut w = Walker::new(Default::default(), opts).unwrap();
    for mode in [ActionMode::Residual, ActionMode::Reflex] {
        let v = spec(|s| {
            s.action_mode = mode;
            s.reset_noise = quiet();
        });
        let mut env = Env::new(v.clone());
        let mut obs = vec![0.0; v.obs_dim()];
        env.reset(Some(3), &mut obs).unwrap();
        let a = vec![0.0; v.action_dim()];
        for _ in 0..30 {
            env.step(&a, &mut obs).unwrap();
        }
        if mode == ActionMode::Residual {
            w.advance(0.3);
        }
        assert_eq!(env.walker().unwrap().state().x, w.state().x, "{mode:?}");
    }
}

#[test]
fn same_seed_is_bit_identical_and_seeds_differ() {
    let v = spec(|_| {});
    let run = |seed| {
        let mut env = Env::new(v.clone());
        let mut obs = vec![0.0; v.obs_dim()];
        env.reset(Some(seed), &mut obs).unwrap();
        let mut out = obs.clone();
        for k in 0..10 {
            let a: Vec<f32> = (0..14)
                .map(|i| ((i + k) as f32 * 0.37).sin() * 0.3)
                .collect();
            env.step(&a, &mut obs).unwrap();
            out.extend_from_slice(&obs);
        }
        out
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn bad_actions_are_errors_and_change_nothing() {
    let v = spec(|_| {});
    let mut env = Env::new(v.clone());
    let mut obs = vec![0.0; v.obs_dim()];
    assert!(matches!(
        env.step(&[0.0; 14], &mut obs),
        Err(SpecError::Protocol(_))
    ));
    env.reset(Some(1), &mut obs).unwrap();
    let before = env.walker().unwrap().state().x;
    let mut a = [0.0f32; 14];
    a[3] = f32::NAN;
    let e = env.step(&a, &mut obs).unwrap_err();
    assert!(e.to_string().contains("action[3] = NaN"), "{e}");
    a[3] = 1.5;
    let e = env.step(&a, &mut obs).unwrap_err();
    assert!(e.to_string().contains("1.5"), "{e}");
    let e = env.step(&a[..13], &mut obs).unwrap_err();
    assert!(matches!(e, SpecError::ActionShape { .. }), "{e}");
    assert_eq!(env.walker().unwrap().state().x, before);
    assert_eq!(env.elapsed_steps(), 0);
    // Clipping on request.
    let v = spec(|s| s.clip_actions = true);
    let mut env = Env::new(v);
    env.reset(Some(1), &mut obs).unwrap();
    env.step(&a, &mut obs).unwrap();
}

#[test]
fn time_limit_truncates_and_a_collapse_terminates() {
    let v = spec(|s| s.max_episode_seconds = 0.05);
    let mut env = Env::new(v.clone());
    let mut obs = vec![0.0; v.obs_dim()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut last = None;
    for _ in 0..5 {
        last = Some(env.step(&[0.0; 14], &mut obs).unwrap());
    }
    let last = last.unwrap();
    assert!(last.truncated && !last.terminated);
    assert_eq!(last.reason, EndReason::TimeLimit);
    assert!(env.is_done());

    // No stimulation at all: the walker collapses.
    let v = spec(|s| {
        s.action_mode = ActionMode::Stimulation;
        s.reward.fall = 10.0;
    });
    let mut env = Env::new(v.clone());
    env.reset(Some(0), &mut obs).unwrap();
    let out = (0..300)
        .map(|_| env.step(&[0.0; 14], &mut obs).unwrap())
        .find(|o| o.terminated || o.truncated)
        .expect("falls within 3 s");
    assert!(out.terminated, "{out:?}");
    assert!(
        matches!(
            out.reason,
            EndReason::JointRange | EndReason::PelvisLow | EndReason::NonFootContact
        ),
        "{out:?}"
    );
    assert_eq!(out.terms[RewardTerm::Fall as usize], -1.0);
}

#[test]
fn reward_is_the_weighted_sum_of_its_terms() {
    let v = spec(|s| {
        s.reward.velocity = 2.0;
        s.reward.alive = 0.5;
        s.reward.effort = 3.0;
    });
    let mut env = Env::new(v.clone());
    let mut obs = vec![0.0; v.obs_dim()];
    env.reset(Some(0), &mut obs).unwrap();
    let o = env.step(&[0.2; 14], &mut obs).unwrap();
    let t = o.terms;
    let expect = 2.0 * t[0] + 0.5 * t[1] + 3.0 * t[2];
    assert!((o.reward - expect).abs() < 1e-12);
    assert!(t[0] > 0.0 && t[0] <= 1.0);
    assert_eq!(t[1], 1.0);
    assert!(t[2] < 0.0 && t[2] >= -1.0);
}

#[test]
fn stimulation_mode_drives_the_activations() {
    let v = spec(|s| s.action_mode = ActionMode::Stimulation);
    let mut env = Env::new(v.clone());
    let mut obs = vec![0.0; v.obs_dim()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut a = [0.0f32; 14];
    a[0] = 1.0; // left SOL
    for _ in 0..5 {
        env.step(&a, &mut obs).unwrap();
    }
    // Activation block starts at 29: left SOL high, right SOL low.
    assert!(obs[29] > 0.5, "{}", obs[29]);
    assert!(obs[29 + 7] < 0.1, "{}", obs[36]);
}

#[test]
fn walking_reports_stride_r2() {
    let v = spec(|s| s.reward.ip_r2 = 1.0);
    let mut env = Env::new(v.clone());
    let mut obs = vec![0.0; v.obs_dim()];
    env.reset(Some(0), &mut obs).unwrap();
    let mut strides = 0;
    for _ in 0..400 {
        let o = env.step(&[0.0; 14], &mut obs).unwrap();
        assert!(!o.terminated && !o.truncated, "{o:?}");
        if o.stride_done {
            strides += 1;
            let r2 = o.terms[RewardTerm::IpR2 as usize];
            assert!(r2.is_finite() && r2 <= 1.0, "{r2}");
        }
    }
    assert!(strides >= 2, "{strides}");
    let g = env.gait_stats();
    assert!(g.mean_speed > 0.8 && g.mean_speed < 2.0, "{g:?}");
    assert!(g.mean_step_length > 0.4, "{g:?}");
    assert!(g.mean_cf > 0.0 && g.mean_cf < 1.0, "{g:?}");
    assert!(g.mean_r2.is_finite(), "{g:?}");
}

fn batch_trace(n: usize, threads: Option<usize>, mode: AutoresetMode) -> Vec<f64> {
    let v = spec(|s| s.max_episode_seconds = 0.12);
    let mut b = BatchEnv::new(v, n, mode, threads).unwrap();
    b.reset(Some(10)).unwrap();
    let mut out: Vec<f64> = b.buffers.obs.iter().map(|&x| f64::from(x)).collect();
    for k in 0..30 {
        let a: Vec<f32> = (0..n * 14)
            .map(|i| ((i * 7 + k) as f32 * 0.11).sin() * 0.4)
            .collect();
        b.step(&a).unwrap();
        let bu = &b.buffers;
        out.extend(bu.obs.iter().map(|&x| f64::from(x)));
        out.extend(&bu.reward);
        out.extend(bu.terminated.iter().map(|&x| f64::from(u8::from(x))));
        out.extend(bu.truncated.iter().map(|&x| f64::from(u8::from(x))));
        out.extend(bu.final_obs.iter().map(|&x| f64::from(x)));
    }
    out
}

#[test]
fn batch_results_do_not_depend_on_the_thread_count() {
    for mode in [AutoresetMode::NextStep, AutoresetMode::SameStep] {
        let one = batch_trace(3, Some(1), mode);
        let two = batch_trace(3, Some(2), mode);
        let global = batch_trace(3, None, mode);
        assert!(one == two && one == global, "{mode:?}");
    }
}

/// Env i of a batch is the single env seeded with seed + i, with next-step autoreset done by
/// hand.
#[test]
fn batch_equals_n_single_envs() {
    let v = spec(|s| s.max_episode_seconds = 0.12);
    let n = 3;
    let mut b = BatchEnv::new(v.clone(), n, AutoresetMode::NextStep, Some(2)).unwrap();
    b.reset(Some(10)).unwrap();
    let mut singles: Vec<Env> = (0..n).map(|_| Env::new(v.clone())).collect();
    let mut obs = vec![vec![0.0f32; v.obs_dim()]; n];
    for (i, e) in singles.iter_mut().enumerate() {
        e.reset(Some(10 + i as u64), &mut obs[i]).unwrap();
    }
    let o = v.obs_dim();
    for k in 0..30 {
        let a: Vec<f32> = (0..n * 14)
            .map(|i| ((i * 3 + k) as f32 * 0.2).cos() * 0.5)
            .collect();
        b.step(&a).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            let (reward, term, trunc) = if e.is_done() {
                e.reset(None, &mut obs[i]).unwrap();
                (0.0, false, false)
            } else {
                let r = e.step(&a[i * 14..(i + 1) * 14], &mut obs[i]).unwrap();
                (r.reward, r.terminated, r.truncated)
            };
            assert_eq!(
                &b.buffers.obs[i * o..(i + 1) * o],
                &obs[i][..],
                "env {i} step {k}"
            );
            assert_eq!(b.buffers.reward[i], reward);
            assert_eq!(b.buffers.terminated[i], term);
            assert_eq!(b.buffers.truncated[i], trunc);
        }
    }
}

#[test]
fn same_step_autoreset_keeps_the_final_observation() {
    let v = spec(|s| s.max_episode_seconds = 0.03);
    let mut b = BatchEnv::new(v.clone(), 2, AutoresetMode::SameStep, Some(1)).unwrap();
    b.reset(Some(0)).unwrap();
    let a = vec![0.0f32; 28];
    b.step(&a).unwrap();
    b.step(&a).unwrap();
    assert!(!b.buffers.has_final.iter().any(|&x| x));
    b.step(&a).unwrap();
    assert!(b.buffers.truncated.iter().all(|&x| x));
    assert!(b.buffers.has_final.iter().all(|&x| x));
    assert_eq!(b.buffers.episode_length, vec![3, 3]);
    assert_ne!(b.buffers.final_obs, b.buffers.obs);
    // The new episode has started: the next step is a normal step.
    b.step(&a).unwrap();
    assert!(!b.buffers.truncated.iter().any(|&x| x));
    assert!(b.envs().iter().all(|e| e.elapsed_steps() == 1));

    let mut d = BatchEnv::new(v, 1, AutoresetMode::Disabled, None).unwrap();
    d.reset(Some(0)).unwrap();
    for _ in 0..3 {
        d.step(&a[..14]).unwrap();
    }
    assert!(matches!(d.step(&a[..14]), Err(SpecError::Protocol(_))));
}

/// A row of `final_obs` shows an ending of this very step or is zero: never an older ending
/// of an env that is walking on (the bridge's replies and the Python vector env rely on it).
#[test]
fn final_obs_rows_of_envs_that_did_not_end_are_zero() {
    let v = spec(|s| s.action_mode = ActionMode::Stimulation);
    let mut b = BatchEnv::new(v, 2, AutoresetMode::SameStep, Some(1)).unwrap();
    b.reset(Some(0)).unwrap();
    let o = b.obs_dim();
    assert!(b.buffers.final_obs.iter().all(|&x| x == 0.0));
    // Env 0 gets no stimulation, env 1 a constant 0.3: both collapse, at different steps.
    let actions: Vec<f32> = (0..28).map(|i| if i < 14 { 0.0 } else { 0.3 }).collect();
    let mut alone = 0;
    for t in 0..300 {
        b.step(&actions).unwrap();
        let bu = &b.buffers;
        for (i, row) in bu.final_obs.chunks(o).enumerate() {
            if bu.has_final[i] {
                assert!(row.iter().any(|&x| x != 0.0), "row {i} at step {t}");
            } else {
                assert!(row.iter().all(|&x| x == 0.0), "stale row {i} at step {t}");
            }
        }
        alone += usize::from(bu.has_final[0] != bu.has_final[1]);
    }
    assert!(alone >= 2, "the envs never ended apart ({alone})");
    b.reset(Some(0)).unwrap();
    assert!(
        b.buffers.final_obs.iter().all(|&x| x == 0.0),
        "a reset ends nothing"
    );
}

#[test]
fn batch_rejects_bad_shapes_and_values_before_moving() {
    let v = spec(|_| {});
    let mut b = BatchEnv::new(v.clone(), 2, AutoresetMode::NextStep, Some(1)).unwrap();
    b.reset(Some(0)).unwrap();
    let obs0 = b.buffers.obs.clone();
    assert!(matches!(
        b.step(&[0.0; 14]),
        Err(SpecError::ActionShape { .. })
    ));
    let mut a = vec![0.0f32; 28];
    a[20] = f32::INFINITY;
    let e = b.step(&a).unwrap_err();
    assert!(e.to_string().contains("action[20]"), "{e}");
    assert_eq!(b.buffers.obs, obs0);
    assert!(b.envs().iter().all(|e| e.elapsed_steps() == 0));
    assert!(BatchEnv::new(v.clone(), 0, AutoresetMode::NextStep, None).is_err());
    assert!(BatchEnv::new(v, 2, AutoresetMode::NextStep, Some(0)).is_err());
}

/// The env's per-stride margin of stability, taken at the walker's leg-contact touchdowns, agrees
/// with the offline analysis at its GRF-threshold heel strikes (docs/metrics.md §4.1) on the
/// default gait: same sign, within 1 cm.
#[test]
fn stride_mos_matches_the_offline_analysis() {
    let v = spec(|s| s.reset_noise = quiet());
    let mut env = Env::new(v.clone());
    let mut obs = vec![0.0; v.obs_dim()];
    env.reset(Some(0), &mut obs).unwrap();
    for _ in 0..800 {
        env.step(&[0.0; 14], &mut obs).unwrap();
    }
    let g = env.gait_stats();
    assert!(g.stride_mos.is_finite() && g.mean_mos.is_finite(), "{g:?}");

    let model = v.spec.model.clone();
    let opts = SimOptions {
        record_interval: Some(1e-3),
        ..SimOptions::default()
    };
    let mut w = Walker::new(model.clone(), opts).unwrap();
    w.run(8.0);
    let analysis = AnalysisOptions {
        skip_seconds: 4.0,
        ..AnalysisOptions::default()
    };
    let m = analyze(w.trajectory(), &model, &analysis).unwrap();
    let last: Vec<f64> = m.mos.iter().rev().take(2).map(|s| s.mos).collect();
    let offline = last.iter().sum::<f64>() / last.len() as f64;
    assert!(
        (g.stride_mos - offline).abs() < 0.01,
        "env {} vs analysis {offline}",
        g.stride_mos
    );
}
