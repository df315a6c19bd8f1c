//! A walker's state is the whole run: saved with `Walker::state` and given back with
//! `Walker::set_state`, the walk that follows is bit-identical, summary, events and trajectory
//! included; the reflex input changes the controller without touching the model.

use env_core::body::Leg;
use env_core::sim::{StepDownAt, Terrain};
use env_core::{GaitSummary, Model, SimOptions, Walker};

/// Debug text prints every f64 with round-trip digits (and NaN as NaN), so equal text is equal
/// bits, even where `==` fails on the NaN centre of pressure of an unloaded foot.
fn bits(v: &impl std::fmt::Debug) -> String {
    format!("{v:?}")
}

/// Summary (wall time zeroed), events and trajectory after advancing `seconds`.
fn walk_on(w: &mut Walker, seconds: f64) -> (String, String, String) {
    w.advance(seconds);
    let summary = GaitSummary::of(w, 0.0);
    (bits(&summary), bits(&w.events()), bits(w.trajectory()))
}

#[test]
fn save_restore() {
    // A step-down placed at 3.5 s: the restored walk must place it again, the same way.
    let options = SimOptions {
        terrain: Terrain::StepDown {
            height: 0.02,
            at: StepDownAt::TouchdownAfter {
                time: 3.5,
                leg: Leg::Left,
                margin: 0.05,
            },
        },
        ..SimOptions::default()
    };
    let mut w = Walker::new(Model::default(), options).unwrap();
    w.advance(3.0);
    let saved = w.state().clone();
    let first = walk_on(&mut w, 2.0);
    assert!(
        w.state().ground.edge_x.is_some(),
        "the edge was placed after the save"
    );
    assert!(w.trajectory().len() > 4000 && w.events().len() > 4);

    w.set_state(saved.clone()).unwrap();
    assert_eq!(w.state().time, 3.0);
    assert_eq!(w.trajectory().len(), saved.record.trajectory.len());
    let again = walk_on(&mut w, 2.0);
    assert!(first.0 == again.0, "summary: {}\nvs {}", first.0, again.0);
    assert!(first.1 == again.1, "events differ");
    assert!(first.2 == again.2, "trajectories differ");

    // A fresh walker given the saved state walks the same way too.
    let mut other = Walker::new(Model::default(), w.options().clone()).unwrap();
    other.set_state(saved).unwrap();
    assert!(walk_on(&mut other, 2.0) == first);
}

#[test]
fn a_state_of_a_walker_with_another_step_is_refused() {
    let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
    let fine = Walker::new(Model::default(), SimOptions::fine()).unwrap();
    let before = bits(w.state());
    let e = w.set_state(fine.state().clone()).unwrap_err();
    assert!(e.to_string().contains("delay lines"), "{e}");
    assert_eq!(bits(w.state()), before, "nothing changed");
}

#[test]
fn the_reflex_input_changes_the_walk_but_not_the_model() {
    let model = Model::default();
    let mut w = Walker::new(model.clone(), SimOptions::default()).unwrap();
    let mut stronger = model.reflex.clone();
    stronger.g_glu *= 1.5;
    w.set_reflex(stronger.clone()).unwrap();
    assert_eq!(
        w.model(),
        &model,
        "the model keeps the values it was built with"
    );
    assert_eq!(w.reflex(), &stronger);
    let changed = w.run(2.0);
    let plain = Walker::new(model, SimOptions::default()).unwrap().run(2.0);
    assert_ne!(changed.distance_m.to_bits(), plain.distance_m.to_bits());
    // Out of bounds: refused, the input stays.
    let mut bad = stronger.clone();
    bad.g_glu = -1.0;
    assert!(w.set_reflex(bad).is_err());
    assert_eq!(w.reflex(), &stronger);
}
