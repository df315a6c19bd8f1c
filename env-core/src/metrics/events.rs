//! Gait events: (time, vertical GRF of each foot, body weight) → contacts, touchdowns,
//! lift-offs, heel strikes, single- and double-support windows and strides.
//! docs/metrics.md §2.1 steps 2–3 (contact threshold, single-support window of S1).
//!
//! Conventions (docs/metrics.md §1, §2.1): a foot is loaded while F_z > threshold · body weight;
//! a contact is a run of loaded samples after the debounce (runs separated by a short gap are
//! joined, short runs dropped), its touchdown its first sample and its lift-off its last. Windows are
//! half-open sample ranges `start..end` between event samples, so consecutive phases tile the
//! record: double support `[TD, TO_other)`, single support `[TO_other, TD_other)`.

use serde::{Deserialize, Serialize};

use super::{checks, MetricsError};

/// Default contact threshold: 5 % of body weight (docs/metrics.md §2.1 step 2, the S1 tool's value).
pub const DEFAULT_CONTACT_THRESHOLD: f64 = 0.05;

/// A foot of the planar walker (docs/metrics.md §1: both legs in one sagittal plane).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Foot {
    /// The left foot.
    Left,
    /// The right foot.
    Right,
}

impl Foot {
    /// The contralateral foot (docs/metrics.md §2.1 step 3).
    pub fn other(self) -> Foot {
        match self {
            Foot::Left => Foot::Right,
            Foot::Right => Foot::Left,
        }
    }

    /// `left` for the left foot, `right` for the right one: selects a foot's signals
    /// (docs/metrics.md §2.2: only the stance leg's force enters the IP).
    pub fn pick<T>(self, left: T, right: T) -> T {
        match self {
            Foot::Left => left,
            Foot::Right => right,
        }
    }
}

/// How contacts are detected (docs/metrics.md §2.1 step 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EventOptions {
    /// Body weight m·g (N); must be > 0.
    pub body_weight: f64,
    /// Contact threshold as a fraction of body weight (-). Default
    /// [`DEFAULT_CONTACT_THRESHOLD`] = 0.05, the value of the group's tool for force-plate data.
    /// **UNVERIFIED**: the threshold the paper used on simulation output (docs/metrics.md §2.1,
    /// §9 item 1). A higher value ignores light heel sliding at touchdown; a lower one reacts to
    /// smaller loads.
    pub threshold_fraction: f64,
    /// Contact debounce (s); default [`DEFAULT_DEBOUNCE_SECONDS`]. Contacts of one foot
    /// separated by a gap shorter than this are one contact, and a contact shorter than this
    /// with both ends observed is no contact (docs/metrics.md §1). 0 turns it off. Simulated
    /// feet chatter: a ball lifting off at push-off can touch again 1-2 ms later for a few
    /// samples, and a swinging foot can scuff for one; without the debounce each such blip is a
    /// touchdown, a heel strike and a stride without a single-support phase.
    pub debounce_s: f64,
}

/// Default contact debounce: 20 ms, far below what the two rules compare against (a swing, for
/// joining, ≈ 0.45 s; a stance, for dropping, ≈ 0.8 s in the default gait) and above the chatter
/// of the simulated feet (1-3 ms). The gap is measured from the last loaded sample to the next
/// loaded one, the length of a contact from its first to its last loaded sample; the blips
/// seen are far from the 20 ms boundary either way.
pub const DEFAULT_DEBOUNCE_SECONDS: f64 = 0.02;

impl EventOptions {
    /// Options for a body weight (N) with the default threshold fraction (docs/metrics.md §2.1).
    pub fn new(body_weight: f64) -> Self {
        Self {
            body_weight,
            threshold_fraction: DEFAULT_CONTACT_THRESHOLD,
            debounce_s: DEFAULT_DEBOUNCE_SECONDS,
        }
    }

    /// The contact threshold in newtons: `threshold_fraction · body_weight` (docs/metrics.md §2.1).
    pub fn threshold(&self) -> f64 {
        self.threshold_fraction * self.body_weight
    }
}

/// One gait event at a sample (docs/metrics.md §2.1 step 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitEvent {
    /// The foot the event belongs to.
    pub foot: Foot,
    /// Sample index.
    pub index: usize,
    /// Time of that sample (s).
    pub time: f64,
}

/// One contact of a foot: a maximal run of loaded samples, or several joined by the debounce
/// (the samples of a joined gap are unloaded; docs/metrics.md §1, §2.1 step 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Contact {
    /// The foot in contact.
    pub foot: Foot,
    /// First loaded sample.
    pub first: usize,
    /// Last loaded sample (inclusive).
    pub last: usize,
    /// `false` when the contact was already on at the first sample, so `first` is not a
    /// touchdown.
    pub touchdown_observed: bool,
    /// `false` when the contact is still on at the last sample, so `last` is not a lift-off.
    pub liftoff_observed: bool,
}

/// A half-open sample window `start..end` of single or double support
/// (docs/metrics.md §2.1 step 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SupportWindow {
    /// Single support: the stance foot. Double support: the leading foot, i.e. the one that has
    /// just touched down.
    pub foot: Foot,
    /// First sample of the window.
    pub start: usize,
    /// One past the last sample: the sample of the event that ends the window.
    pub end: usize,
    /// Time of `start` (s).
    pub start_time: f64,
    /// Time of `end` (s).
    pub end_time: f64,
}

impl SupportWindow {
    fn new(foot: Foot, start: usize, end: usize, time: &[f64]) -> Self {
        Self {
            foot,
            start,
            end,
            start_time: time[start],
            end_time: time[end],
        }
    }

    /// Duration `end_time − start_time` (s) of the window (docs/metrics.md §2.1 step 3).
    pub fn duration(&self) -> f64 {
        self.end_time - self.start_time
    }
}

/// A stride: from a heel strike to the next heel strike of the same foot (docs/metrics.md §3.2
/// uses strides as the collision period).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stride {
    /// The heel strike that starts the stride.
    pub start: GaitEvent,
    /// The next heel strike of the same foot, which ends it.
    pub end: GaitEvent,
}

impl Stride {
    /// Stride time (s) (docs/model.md §11; docs/metrics.md §8).
    pub fn duration(&self) -> f64 {
        self.end.time - self.start.time
    }
}

/// All gait events of a record, each list in time order (docs/metrics.md §2.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitEvents {
    /// Contacts of both feet, ordered by their first sample.
    pub contacts: Vec<Contact>,
    /// Observed touchdowns of both feet.
    pub touchdowns: Vec<GaitEvent>,
    /// Observed lift-offs of both feet.
    pub liftoffs: Vec<GaitEvent>,
    /// Single-support windows `[TO_prev, TD_next)` of the contralateral foot, as in the S1 tool
    /// (docs/metrics.md §2.1 step 3). With a flight phase instead of double support the window
    /// is clipped to the stance foot's own contact.
    pub single_support: Vec<SupportWindow>,
    /// Double-support windows `[TD, TO_other)`, labelled with the leading foot.
    pub double_support: Vec<SupportWindow>,
    /// Strides between consecutive heel strikes of the same foot.
    pub strides: Vec<Stride>,
}

impl GaitEvents {
    /// Heel strikes: the observed touchdowns. With whole-foot vertical forces a touchdown is the
    /// heel strike whenever the heel lands first, which is the Geyer–Herr model's pattern
    /// (docs/model.md §11: the heel lands first); docs/metrics.md §4.1 evaluates the MoS
    /// at these instants.
    pub fn heel_strikes(&self) -> &[GaitEvent] {
        &self.touchdowns
    }
}

/// Detects the gait events of a record from the vertical GRF of each foot
/// (docs/metrics.md §2.1 steps 2–3).
///
/// `time` (s) must strictly increase; `fz_left`, `fz_right` (N) are the vertical ground reaction
/// forces of the feet (`y` of docs/model.md), sampled with `time`.
///
/// ```
/// use env_core::metrics::{detect_gait_events, EventOptions, Foot};
/// let time: Vec<f64> = (0..8).map(|k| 0.1 * k as f64).collect();
/// let left = [800.0, 800.0, 800.0, 400.0, 0.0, 0.0, 0.0, 500.0];
/// let right = [0.0, 0.0, 300.0, 700.0, 800.0, 800.0, 100.0, 0.0];
/// let events = detect_gait_events(&time, &left, &right, &EventOptions::new(800.0))?;
/// let ss = events.single_support[0];
/// assert_eq!((ss.foot, ss.start, ss.end), (Foot::Right, 3, 7));
/// # Ok::<(), env_core::metrics::MetricsError>(())
/// ```
pub fn detect_gait_events(
    time: &[f64],
    fz_left: &[f64],
    fz_right: &[f64],
    options: &EventOptions,
) -> Result<GaitEvents, MetricsError> {
    checks::time_series(1, time, &[("fz_left", fz_left), ("fz_right", fz_right)])?;
    checks::positive("body_weight", options.body_weight)?;
    checks::positive("threshold_fraction", options.threshold_fraction)?;
    checks::non_negative("debounce_s", options.debounce_s)?;
    let threshold = options.threshold();
    let debounced = |foot, fz| debounce(contacts_of(foot, fz, threshold), time, options.debounce_s);
    let left = debounced(Foot::Left, fz_left);
    let right = debounced(Foot::Right, fz_right);

    let mut contacts: Vec<Contact> = left.iter().chain(&right).copied().collect();
    contacts.sort_by_key(|c| (c.first, c.foot == Foot::Right));

    let event = |foot, index: usize| GaitEvent {
        foot,
        index,
        time: time[index],
    };
    let touchdowns: Vec<GaitEvent> = contacts
        .iter()
        .filter(|c| c.touchdown_observed)
        .map(|c| event(c.foot, c.first))
        .collect();
    let mut liftoffs: Vec<GaitEvent> = contacts
        .iter()
        .filter(|c| c.liftoff_observed)
        .map(|c| event(c.foot, c.last))
        .collect();
    liftoffs.sort_by_key(|e| (e.index, e.foot == Foot::Right));

    let mut single_support = Vec::new();
    let mut double_support = Vec::new();
    for c in &contacts {
        let others = c.foot.pick(&right, &left);
        // Contralateral contacts that began no later than `c` (the last is `prev`) and after it.
        let split = others.partition_point(|o| o.first <= c.first);
        let prev = split.checked_sub(1).map(|k| others[k]);
        let next = others.get(split);
        if let (Some(p), Some(q)) = (prev, next) {
            let start = p.last.max(c.first);
            let end = q.first.min(c.last + 1);
            if start < end {
                single_support.push(SupportWindow::new(c.foot, start, end, time));
            }
        }
        if let Some(p) = prev.filter(|p| p.first < c.first && c.first < p.last) {
            if p.liftoff_observed {
                double_support.push(SupportWindow::new(c.foot, c.first, p.last, time));
            }
        }
    }

    let mut strides: Vec<Stride> = [Foot::Left, Foot::Right]
        .into_iter()
        .flat_map(|foot| {
            let strikes: Vec<GaitEvent> = touchdowns
                .iter()
                .filter(|e| e.foot == foot)
                .copied()
                .collect();
            let pairs = strikes.windows(2).map(|w| Stride {
                start: w[0],
                end: w[1],
            });
            pairs.collect::<Vec<_>>()
        })
        .collect();
    strides.sort_by_key(|s| s.start.index);

    Ok(GaitEvents {
        contacts,
        touchdowns,
        liftoffs,
        single_support,
        double_support,
        strides,
    })
}

/// The contacts of one foot: maximal runs of samples with `fz > threshold`.
fn contacts_of(foot: Foot, fz: &[f64], threshold: f64) -> Vec<Contact> {
    let n = fz.len();
    let mut contacts = Vec::new();
    let mut k = 0;
    while k < n {
        if fz[k] > threshold {
            let first = k;
            while k + 1 < n && fz[k + 1] > threshold {
                k += 1;
            }
            contacts.push(Contact {
                foot,
                first,
                last: k,
                touchdown_observed: first > 0,
                liftoff_observed: k + 1 < n,
            });
        }
        k += 1;
    }
    contacts
}

/// Contacts of one foot with the chatter removed (docs/metrics.md §1): runs separated by less
/// than `debounce` seconds are joined, then runs shorter than it with both ends observed are
/// dropped. Joining first keeps a chattering touchdown's first sample as its touchdown.
fn debounce(contacts: Vec<Contact>, time: &[f64], debounce: f64) -> Vec<Contact> {
    let mut joined: Vec<Contact> = Vec::with_capacity(contacts.len());
    for c in contacts {
        match joined.last_mut() {
            Some(prev) if time[c.first] - time[prev.last] < debounce => {
                prev.last = c.last;
                prev.liftoff_observed = c.liftoff_observed;
            }
            _ => joined.push(c),
        }
    }
    joined.retain(|c| {
        let observed = c.touchdown_observed && c.liftoff_observed;
        !(observed && time[c.last] - time[c.first] < debounce)
    });
    joined
}

#[cfg(test)]
mod tests {
    use super::*;

    const BW: f64 = 800.0;

    /// Vertical force of one foot: body weight inside the inclusive sample ranges, else zero.
    fn loads(n: usize, contacts: &[(usize, usize)]) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let on = contacts.iter().any(|&(a, b)| (a..=b).contains(&k));
                if on {
                    BW
                } else {
                    0.0
                }
            })
            .collect()
    }

    fn time(n: usize) -> Vec<f64> {
        (0..n).map(|k| 0.01 * k as f64).collect()
    }

    /// Walking with double support; the left foot is down at the start, the right at the end.
    fn walk() -> GaitEvents {
        let n = 300;
        let left = loads(n, &[(0, 60), (100, 160), (200, 260)]);
        let right = loads(n, &[(50, 110), (150, 210), (250, 299)]);
        detect_gait_events(&time(n), &left, &right, &EventOptions::new(BW)).unwrap()
    }

    fn spans(windows: &[SupportWindow]) -> Vec<(Foot, usize, usize)> {
        windows.iter().map(|w| (w.foot, w.start, w.end)).collect()
    }

    #[test]
    fn touchdowns_and_liftoffs_are_the_first_and_last_loaded_samples() {
        let e = walk();
        let at =
            |events: &[GaitEvent]| events.iter().map(|e| (e.foot, e.index)).collect::<Vec<_>>();
        use Foot::{Left as L, Right as R};
        assert_eq!(
            at(&e.touchdowns),
            [(R, 50), (L, 100), (R, 150), (L, 200), (R, 250)]
        );
        assert_eq!(
            at(&e.liftoffs),
            [(L, 60), (R, 110), (L, 160), (R, 210), (L, 260)]
        );
        assert_eq!(e.heel_strikes(), e.touchdowns.as_slice());
        assert!((e.touchdowns[1].time - 1.0).abs() < 1e-12);
        assert!(!e.contacts[0].touchdown_observed && !e.contacts[5].liftoff_observed);
    }

    #[test]
    fn single_support_runs_from_contralateral_liftoff_to_contralateral_touchdown() {
        use Foot::{Left as L, Right as R};
        let e = walk();
        assert_eq!(
            spans(&e.single_support),
            [(R, 60, 100), (L, 110, 150), (R, 160, 200), (L, 210, 250)]
        );
        assert_eq!(
            spans(&e.double_support),
            [
                (R, 50, 60),
                (L, 100, 110),
                (R, 150, 160),
                (L, 200, 210),
                (R, 250, 260)
            ]
        );
        assert!((e.single_support[0].duration() - 0.4).abs() < 1e-12);
    }

    #[test]
    fn support_phases_tile_the_record_between_first_touchdown_and_last_liftoff() {
        let e = walk();
        let mut all = [e.single_support.clone(), e.double_support.clone()].concat();
        all.sort_by_key(|w| w.start);
        assert_eq!(all.first().map(|w| w.start), Some(50));
        assert_eq!(all.last().map(|w| w.end), Some(260));
        assert!(all.windows(2).all(|w| w[0].end == w[1].start), "{all:?}");
    }

    #[test]
    fn strides_join_consecutive_heel_strikes_of_one_foot() {
        let e = walk();
        let s: Vec<_> = e
            .strides
            .iter()
            .map(|s| (s.start.foot, s.start.index, s.end.index))
            .collect();
        assert_eq!(
            s,
            [
                (Foot::Right, 50, 150),
                (Foot::Left, 100, 200),
                (Foot::Right, 150, 250)
            ]
        );
        assert!(e.strides.iter().all(|s| (s.duration() - 1.0).abs() < 1e-12));
    }

    #[test]
    fn loads_below_the_threshold_are_not_contacts() {
        let n = 300;
        let left = loads(n, &[(0, 60), (100, 160), (200, 260)]);
        let mut right = loads(n, &[(50, 110), (150, 210), (250, 299)]);
        right[120..125].fill(30.0); // 3.75 % of body weight, in swing
        let t = time(n);
        let default = detect_gait_events(&t, &left, &right, &EventOptions::new(BW)).unwrap();
        assert_eq!(default, walk());
        let sensitive = EventOptions {
            threshold_fraction: 0.01,
            ..EventOptions::new(BW)
        };
        let e = detect_gait_events(&t, &left, &right, &sensitive).unwrap();
        assert_eq!(e.contacts.len(), 7);
    }

    /// The walk of [`walk`] recorded every 1 ms (a simulated walk's rate), 10x slower.
    fn walk_1ms(extra_left: &[(usize, usize)], extra_right: &[(usize, usize)]) -> [Vec<f64>; 3] {
        let n = 3000;
        let mut left = vec![(0, 600), (1000, 1600), (2000, 2600)];
        let mut right = vec![(500, 1100), (1500, 2100), (2500, 2999)];
        left.extend_from_slice(extra_left);
        right.extend_from_slice(extra_right);
        let time = (0..n).map(|k| 1e-3 * k as f64).collect();
        [time, loads(n, &left), loads(n, &right)]
    }

    #[test]
    fn chatter_after_liftoff_and_a_swing_scuff_are_not_contacts() {
        let [t, left, right] = walk_1ms(&[], &[]);
        let clean = detect_gait_events(&t, &left, &right, &EventOptions::new(BW)).unwrap();
        // The left ball touches again 2 ms after its lift-off for 3 samples (as a simulated
        // push-off does), and the right foot scuffs the ground for 2 samples in mid-swing.
        let [_, left, right] = walk_1ms(&[(1602, 1604)], &[(1300, 1301)]);
        let opts = EventOptions::new(BW);
        let e = detect_gait_events(&t, &left, &right, &opts).unwrap();
        assert_eq!(e.contacts.len(), clean.contacts.len(), "{:?}", e.contacts);
        assert_eq!(e.touchdowns, clean.touchdowns);
        assert_eq!(e.strides, clean.strides);
        // The joined contact lifts off at the chatter's last sample.
        assert!(e
            .liftoffs
            .iter()
            .any(|l| l.foot == Foot::Left && l.index == 1604));
        assert_eq!(e.single_support.len(), clean.single_support.len());
        // Without the debounce each blip is a contact, and the chatter a stride of its own
        // without a single-support phase.
        let raw = EventOptions {
            debounce_s: 0.0,
            ..opts
        };
        let e = detect_gait_events(&t, &left, &right, &raw).unwrap();
        assert_eq!(e.contacts.len(), clean.contacts.len() + 2);
        let chatter = e.strides.iter().find(|s| s.start.index == 1602).unwrap();
        assert!(!e
            .single_support
            .iter()
            .any(|w| w.start >= chatter.start.index && w.end <= chatter.end.index));
    }

    #[test]
    fn contacts_at_the_record_ends_are_never_dropped() {
        // A contact still on at the last sample (or on at the first) has an unknown length.
        let [t, mut left, right] = walk_1ms(&[], &[]);
        left[2997..].fill(BW);
        let e = detect_gait_events(&t, &left, &right, &EventOptions::new(BW)).unwrap();
        let last = e.contacts.iter().rfind(|c| c.foot == Foot::Left).unwrap();
        assert_eq!((last.first, last.liftoff_observed), (2997, false));
        let err = EventOptions {
            debounce_s: f64::NAN,
            ..EventOptions::new(BW)
        };
        let err = detect_gait_events(&t, &left, &right, &err).unwrap_err();
        assert!(err.to_string().contains("debounce_s"), "{err}");
    }

    #[test]
    fn with_flight_phases_single_support_is_the_stance_contact_itself() {
        let n = 240;
        let left = loads(n, &[(0, 40), (120, 160)]);
        let right = loads(n, &[(60, 100), (180, 220)]);
        let e = detect_gait_events(&time(n), &left, &right, &EventOptions::new(BW)).unwrap();
        assert_eq!(
            spans(&e.single_support),
            [(Foot::Right, 60, 101), (Foot::Left, 120, 161)]
        );
        assert!(e.double_support.is_empty());
    }

    #[test]
    fn bad_inputs_are_errors_quoting_the_values() {
        let t = time(4);
        let opts = EventOptions::new(BW);
        let err = detect_gait_events(&t, &[0.0; 4], &[0.0; 3], &opts).unwrap_err();
        assert_eq!(
            err,
            MetricsError::LengthMismatch {
                name: "fz_right",
                len: 3,
                reference: "time",
                expected: 4
            }
        );
        let err =
            detect_gait_events(&[0.0, 0.1, 0.1, 0.2], &[0.0; 4], &[0.0; 4], &opts).unwrap_err();
        assert!(
            matches!(err, MetricsError::TimeNotIncreasing { index: 2, .. }),
            "{err}"
        );
        let err =
            detect_gait_events(&t, &[0.0; 4], &[0.0; 4], &EventOptions::new(-1.0)).unwrap_err();
        assert!(err.to_string().contains("-1"), "{err}");
        let err = detect_gait_events(&[], &[], &[], &opts).unwrap_err();
        assert_eq!(err, MetricsError::Empty { name: "time" });
    }
}
