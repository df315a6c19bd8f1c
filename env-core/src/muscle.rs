//! Muscle-tendon units: joint angles → MTU lengths and lever arms (docs/model.md §4); (activation, fibre
//! length, MTU length) → tendon force and fibre velocity (docs/model.md §5); forces → joint torques.
//!
//! All functions are pure. The force balance is the one the Simulink implements, with the
//! parallel element inside the force-velocity denominator (docs/model.md §5.3, §10 #6).

use crate::params::{Attachments, ConstantLever, MtuParams, Muscle, MuscleParams, VariableLever};

/// Lever arm of a variable-lever attachment, `r0·cos(φ − φ_max)` (docs/model.md §4.1).
pub fn variable_lever(a: &VariableLever, phi: f64) -> f64 {
    lever_of_cosine(a, (phi - a.phi_max).cos())
}

/// [`variable_lever`] with `cos(φ − φ_max)` given.
fn lever_of_cosine(a: &VariableLever, cosine: f64) -> f64 {
    a.r0 * cosine
}

/// Length change of a variable-lever attachment, `ρ·r0·[sin(φ_ref − φ_max) − sin(φ − φ_max)]`.
pub fn variable_length_change(a: &VariableLever, phi: f64) -> f64 {
    length_change(a, reference_sine(a), phi)
}

/// `sin(φ_ref − φ_max)` of a variable-lever attachment: a constant of the model.
fn reference_sine(a: &VariableLever) -> f64 {
    (a.phi_ref - a.phi_max).sin()
}

/// [`variable_length_change`] with its constant `sin(φ_ref − φ_max)` given.
fn length_change(a: &VariableLever, reference_sine: f64, phi: f64) -> f64 {
    length_change_of_sine(a, reference_sine, (phi - a.phi_max).sin())
}

/// [`length_change`] with `sin(φ − φ_max)` given.
fn length_change_of_sine(a: &VariableLever, reference_sine: f64, sine: f64) -> f64 {
    a.rho * a.r0 * (reference_sine - sine)
}

/// Length change of a hip attachment, `ρ·r0·(φ − φ_ref)` (sign applied by the caller).
pub fn constant_length_change(a: &ConstantLever, phi: f64) -> f64 {
    a.rho * a.r0 * (phi - a.phi_ref)
}

/// MTU lengths and lever arms of one leg at joint angles (ankle, knee, hip).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegGeometry {
    /// MTU lengths (m), in [`Muscle::ALL`] order.
    pub length: [f64; 7],
    /// Lever arms (m): SOL, TA, GAS at the ankle.
    pub ankle_levers: [f64; 3],
    /// Lever arms (m): VAS, GAS at the knee, HAM at the knee.
    pub knee_levers: [f64; 3],
    /// Lever arms (m): GLU, HAM at the hip, HFL.
    pub hip_levers: [f64; 3],
}

/// MTU lengths and levers of one leg (docs/model.md §4.2).
pub fn leg_geometry(p: &MuscleParams, angles: [f64; 3]) -> LegGeometry {
    GeometryLaw::new(p).leg(angles)
}

/// The muscle geometry's constants (docs/model.md §4), derived once per model (`Plant` keeps
/// one): each variable lever's `sin(φ_ref − φ_max)` and each MTU's rest length l_opt + l_slack.
/// Evaluated on the spot, those sines were a quarter of the sines of a default-scheme step.
#[derive(Clone, Debug)]
pub struct GeometryLaw {
    attachments: Attachments,
    /// `sin(φ_ref − φ_max)` of SOL, TA, GAS (ankle), GAS (knee), VAS, HAM (knee).
    reference_sines: [f64; 6],
    /// l_opt + l_slack per MTU, in [`Muscle::ALL`] order.
    rest_length: [f64; 7],
}

impl GeometryLaw {
    /// The constants of `p`.
    pub fn new(p: &MuscleParams) -> Self {
        let a = &p.attachments;
        Self {
            reference_sines: [
                &a.sol,
                &a.ta,
                &a.gas_ankle,
                &a.gas_knee,
                &a.vas,
                &a.ham_knee,
            ]
            .map(reference_sine),
            rest_length: Muscle::ALL.map(|m| p.of(m).l_opt + p.of(m).l_slack),
            attachments: a.clone(),
        }
    }

    /// MTU lengths and levers of one leg at joint angles (ankle, knee, hip).
    pub fn leg(&self, angles: [f64; 3]) -> LegGeometry {
        let a = &self.attachments;
        // The lengths need the sines of the lever angles, the levers their cosines: one
        // `sin_cos` per lever gives both.
        let [sol, ta, gas_ankle, gas_knee, vas, ham_knee] =
            self.lever_angles(angles).map(f64::sin_cos);
        LegGeometry {
            length: self.lengths_of(
                [sol.0, ta.0, gas_ankle.0, gas_knee.0, vas.0, ham_knee.0],
                angles[2],
            ),
            ankle_levers: [
                lever_of_cosine(&a.sol, sol.1),
                lever_of_cosine(&a.ta, ta.1),
                lever_of_cosine(&a.gas_ankle, gas_ankle.1),
            ],
            knee_levers: [
                lever_of_cosine(&a.vas, vas.1),
                lever_of_cosine(&a.gas_knee, gas_knee.1),
                lever_of_cosine(&a.ham_knee, ham_knee.1),
            ],
            hip_levers: [a.glu.r0, a.ham_hip.r0, a.hfl.r0],
        }
    }

    /// MTU lengths alone (m), in [`Muscle::ALL`] order: what the muscle substeps' length path
    /// needs at the predicted end posture.
    pub fn lengths(&self, angles: [f64; 3]) -> [f64; 7] {
        self.lengths_of(self.lever_angles(angles).map(f64::sin), angles[2])
    }

    /// φ − φ_max of the six variable levers, in the order of `reference_sines`.
    fn lever_angles(&self, [ankle, knee, _]: [f64; 3]) -> [f64; 6] {
        let a = &self.attachments;
        [
            ankle - a.sol.phi_max,
            ankle - a.ta.phi_max,
            ankle - a.gas_ankle.phi_max,
            knee - a.gas_knee.phi_max,
            knee - a.vas.phi_max,
            knee - a.ham_knee.phi_max,
        ]
    }

    /// The MTU lengths from the sines of the lever angles and the hip angle.
    fn lengths_of(&self, sines: [f64; 6], hip: f64) -> [f64; 7] {
        let a = &self.attachments;
        let change = |k: usize, l: &VariableLever| {
            length_change_of_sine(l, self.reference_sines[k], sines[k])
        };
        let l0 = |m: Muscle| self.rest_length[m.index()];
        [
            l0(Muscle::Sol) + change(0, &a.sol),
            l0(Muscle::Ta) - change(1, &a.ta),
            l0(Muscle::Gas) + change(2, &a.gas_ankle) - change(3, &a.gas_knee),
            l0(Muscle::Vas) + change(4, &a.vas),
            l0(Muscle::Ham) - constant_length_change(&a.ham_hip, hip) - change(5, &a.ham_knee),
            l0(Muscle::Glu) - constant_length_change(&a.glu, hip),
            l0(Muscle::Hfl) + constant_length_change(&a.hfl, hip),
        ]
    }
}

/// Muscle joint torques (ankle, knee, hip) from MTU forces; extension positive (docs/model.md §4.3).
pub fn joint_torques(g: &LegGeometry, f: &[f64; 7]) -> [f64; 3] {
    use Muscle::*;
    let [r_sol, r_ta, r_gas_a] = g.ankle_levers;
    let [r_vas, r_gas_k, r_ham_k] = g.knee_levers;
    let [r_glu, r_ham_h, r_hfl] = g.hip_levers;
    [
        r_sol * f[Sol.index()] + r_gas_a * f[Gas.index()] - r_ta * f[Ta.index()],
        r_vas * f[Vas.index()] - r_gas_k * f[Gas.index()] - r_ham_k * f[Ham.index()],
        r_glu * f[Glu.index()] + r_ham_h * f[Ham.index()] - r_hfl * f[Hfl.index()],
    ]
}

/// The muscle law's shared constants (docs/model.md §5.3), derived once from the parameters:
/// `ln c` and the reciprocals of the parameters the law divides by. The integrators evaluate the
/// law 14 times per substep and every fibre is a chain of dependent substeps: a logarithm per
/// call cost as much as the rest of the law, and a division by a parameter puts the divider's
/// latency on that chain where a product does not (docs/model.md §8.5). Every function of the
/// law, public or not, goes through these, so each formula is written once.
#[derive(Clone, Copy, Debug)]
pub struct MuscleLaw {
    ln_c: f64,
    width: f64,
    inv_width: f64,
    inv_half_width: f64,
    inv_ref_strain: f64,
    eccentric_n: f64,
    curvature_k: f64,
    /// 1 / (N − 1).
    inv_eccentric_span: f64,
}

impl MuscleLaw {
    /// The constants of `p`.
    pub fn new(p: &MuscleParams) -> Self {
        Self {
            ln_c: p.c.ln(),
            width: p.width,
            inv_width: 1.0 / p.width,
            inv_half_width: 1.0 / (0.5 * p.width),
            inv_ref_strain: 1.0 / p.tendon_ref_strain,
            eccentric_n: p.eccentric_n,
            curvature_k: p.curvature_k,
            inv_eccentric_span: 1.0 / (p.eccentric_n - 1.0),
        }
    }

    /// Normalised tendon force `(ε/ε_ref)²` of a strain ε > 0, else 0.
    fn tendon_strain_force(&self, eps: f64) -> f64 {
        if eps > 0.0 {
            (eps * self.inv_ref_strain).powi(2)
        } else {
            0.0
        }
    }

    /// Force-length factor `exp(ln(c)·|(l̃ − 1)/w|³)`.
    fn force_length(&self, l_norm: f64) -> f64 {
        self.force_length_exponent(l_norm).exp()
    }

    /// The exponent `ln(c)·|(l̃ − 1)/w|³` of the force-length factor.
    fn force_length_exponent(&self, l_norm: f64) -> f64 {
        self.ln_c * ((l_norm - 1.0) * self.inv_width).abs().powi(3)
    }

    /// Parallel elastic element, `((l̃ − 1)/w)²` beyond l_opt.
    fn parallel_elastic(&self, l_norm: f64) -> f64 {
        if l_norm > 1.0 {
            ((l_norm - 1.0) * self.inv_width).powi(2)
        } else {
            0.0
        }
    }

    /// Buffer element, `((l̃ − (1 − w))/(w/2))²` below 1 − w.
    fn buffer_elastic(&self, l_norm: f64) -> f64 {
        let l_min = 1.0 - self.width;
        if l_norm < l_min {
            ((l_norm - l_min) * self.inv_half_width).powi(2)
        } else {
            0.0
        }
    }

    /// Inverse force-velocity relation ṽ(f_v) of the Simulink, with its linear eccentric
    /// continuation beyond f_v = N.
    fn inverse_force_velocity(&self, fv: f64) -> f64 {
        let (n, k) = (self.eccentric_n, self.curvature_k);
        if fv <= 1.0 {
            (fv - 1.0) / (1.0 + k * fv)
        } else if fv <= n {
            let u = (fv - n) * self.inv_eccentric_span;
            (1.0 + u) / (1.0 - 7.56 * k * u)
        } else {
            1.0 + 0.01 * (fv - n)
        }
    }
}

/// The law of one MTU: the shared constants and the MTU's own (`Plant` keeps one per muscle).
#[derive(Clone, Copy, Debug)]
pub struct MtuLaw {
    shared: MuscleLaw,
    f_max: f64,
    inv_l_opt: f64,
    inv_l_slack: f64,
    /// v_max·l_opt (m/s).
    max_fibre_speed: f64,
}

impl MtuLaw {
    /// The constants of MTU `m` of the muscles `p`.
    pub fn new(p: &MuscleParams, m: &MtuParams) -> Self {
        Self {
            shared: MuscleLaw::new(p),
            f_max: m.f_max,
            inv_l_opt: 1.0 / m.l_opt,
            inv_l_slack: 1.0 / m.l_slack,
            max_fibre_speed: m.v_max * m.l_opt,
        }
    }

    /// Normalised tendon force of a tendon length `l_se` (m).
    fn tendon_force(&self, l_se: f64) -> f64 {
        self.shared
            .tendon_strain_force(l_se * self.inv_l_slack - 1.0)
    }

    /// Tendon force (N) and fibre velocity dl_ce/dt (m/s) (docs/model.md §5.3).
    pub fn contraction(&self, activation: f64, l_ce: f64, l_mtu: f64) -> (f64, f64) {
        let elastic = self.elastic(l_ce, l_mtu);
        self.velocity(activation, &elastic, elastic.force_length_exponent.exp())
    }

    /// The first stage of [`MtuLaw::contraction`]: the elastic elements, and the exponent of
    /// the force-length factor.
    fn elastic(&self, l_ce: f64, l_mtu: f64) -> Elastic {
        let law = &self.shared;
        let l_norm = l_ce * self.inv_l_opt;
        Elastic {
            tendon: self.tendon_force(l_mtu - l_ce),
            buffer: law.buffer_elastic(l_norm),
            parallel: law.parallel_elastic(l_norm),
            force_length_exponent: law.force_length_exponent(l_norm),
        }
    }

    /// The last stage of [`MtuLaw::contraction`], given the force-length factor: the
    /// force-velocity factor the force balance asks for, and the fibre velocity that gives it.
    fn velocity(&self, activation: f64, e: &Elastic, force_length: f64) -> (f64, f64) {
        let f_v = (e.tendon + e.buffer) / (activation * force_length + e.parallel);
        let v_norm = self.shared.inverse_force_velocity(f_v);
        (self.f_max * e.tendon, self.max_fibre_speed * v_norm)
    }
}

/// The normalised elastic forces of one MTU and the force-length exponent (the first stage of
/// [`MtuLaw::contraction`]).
#[derive(Clone, Copy, Default)]
struct Elastic {
    tendon: f64,
    buffer: f64,
    parallel: f64,
    force_length_exponent: f64,
}

/// [`MtuLaw::contraction`] of `N` MTUs (MTU `k` has law `laws[k % 7]`: both legs, left first),
/// stage by stage across them: every elastic stage, then every exp, then every force-velocity
/// stage. Each MTU's operations are those of `contraction` in its order, so the results are
/// the same to the bit when `force_length(k, e)`, the force-length factor of MTU `k` with
/// exponent `e`, is `e.exp()` (the muscle substeps take it from a [`ForceLengthSeries`]). A law
/// is a chain of an exp and two dependent divisions; one MTU after another, the divider waited
/// on each chain in turn, while the stages side by side give it 14 independent divisions at
/// once (docs/model.md §8.5).
pub fn contractions<const N: usize>(
    laws: &[MtuLaw; 7],
    activation: &[f64; N],
    l_ce: &[f64; N],
    l_mtu: &[f64; N],
    force: &mut [f64; N],
    rate: &mut [f64; N],
    mut force_length: impl FnMut(usize, f64) -> f64,
) {
    // MTU k = 7·leg + i has the law of muscle i.
    let mut elastic = [Elastic::default(); N];
    for leg in 0..N / 7 {
        for (i, law) in laws.iter().enumerate() {
            let k = 7 * leg + i;
            elastic[k] = law.elastic(l_ce[k], l_mtu[k]);
        }
    }
    let mut factor = [0.0; N];
    for k in 0..N {
        factor[k] = force_length(k, elastic[k].force_length_exponent);
    }
    for leg in 0..N / 7 {
        for (i, law) in laws.iter().enumerate() {
            let k = 7 * leg + i;
            (force[k], rate[k]) = law.velocity(activation[k], &elastic[k], factor[k]);
        }
    }
}

/// The force-length factors `exp(E)` of `N` fibres along a path of nearby lengths (the muscle
/// substeps of one macro step), each from the fibre's last one: `exp(E) = exp(E_last)·exp(d)`
/// with `d = E − E_last`, and `exp(d)` by its Taylor polynomial of degree 6. Over a muscle
/// substep of the default scheme `|d|` stays below 1/64 in all but 0.1 % of the calls, and
/// there the polynomial's truncation error, `d⁷/7!` < 5·10⁻¹⁷, is below the rounding of
/// `exp` itself; larger steps and each fibre's first call take `exp`. The exps were 40 % of
/// the law's instructions and an eighth of the default scheme's (docs/model.md §8.5).
#[derive(Clone, Copy, Debug)]
pub struct ForceLengthSeries<const N: usize> {
    exponent: [f64; N],
    factor: [f64; N],
}

impl<const N: usize> Default for ForceLengthSeries<N> {
    /// No fibre has a last factor yet (NaN exponents: every first call takes `exp`).
    fn default() -> Self {
        Self {
            exponent: [f64::NAN; N],
            factor: [f64::NAN; N],
        }
    }
}

impl<const N: usize> ForceLengthSeries<N> {
    /// The largest exponent step taken by the polynomial.
    pub const MAX_STEP: f64 = 1.0 / 64.0;

    /// `exp(exponent)` for fibre `k`, which becomes the fibre's last factor.
    pub fn factor(&mut self, k: usize, exponent: f64) -> f64 {
        let d = exponent - self.exponent[k];
        // NaN (no last factor) fails the comparison too.
        let factor = if d.abs() <= Self::MAX_STEP {
            self.factor[k] * exp_taylor6(d)
        } else {
            exponent.exp()
        };
        self.exponent[k] = exponent;
        self.factor[k] = factor;
        factor
    }
}

/// `exp(d)` to degree 6 in `d`, for `|d|` ≤ [`ForceLengthSeries::MAX_STEP`] (Horner form).
fn exp_taylor6(d: f64) -> f64 {
    1.0 + d * (1.0 + d * (0.5 + d * (1.0 / 6.0 + d * (1.0 / 24.0 + d * (1.0 / 120.0 + d / 720.0)))))
}

/// Normalised tendon force `f_se = (ε/ε_ref)²` for ε > 0 (docs/model.md §5.3).
pub fn tendon_force(p: &MuscleParams, m: &MtuParams, l_se: f64) -> f64 {
    MtuLaw::new(p, m).tendon_force(l_se)
}

/// Force-length factor `exp(ln(c)·|(l̃ − 1)/w|³)`.
pub fn force_length(p: &MuscleParams, l_norm: f64) -> f64 {
    MuscleLaw::new(p).force_length(l_norm)
}

/// Parallel elastic element, `((l̃ − 1)/w)²` beyond l_opt.
pub fn parallel_elastic(p: &MuscleParams, l_norm: f64) -> f64 {
    MuscleLaw::new(p).parallel_elastic(l_norm)
}

/// Buffer element, `((l̃ − (1 − w))/(w/2))²` below 1 − w.
pub fn buffer_elastic(p: &MuscleParams, l_norm: f64) -> f64 {
    MuscleLaw::new(p).buffer_elastic(l_norm)
}

/// Forward force-velocity relation f_v(ṽ) for ṽ in [−1, 1] (lengthening positive).
pub fn force_velocity(p: &MuscleParams, v: f64) -> f64 {
    let (n, k) = (p.eccentric_n, p.curvature_k);
    if v <= 0.0 {
        (1.0 + v) / (1.0 - k * v)
    } else {
        n + (n - 1.0) * (v - 1.0) / (7.56 * k * v + 1.0)
    }
}

/// Inverse force-velocity relation ṽ(f_v) of the Simulink, with its linear eccentric
/// continuation beyond f_v = N (docs/model.md §5.3).
pub fn inverse_force_velocity(p: &MuscleParams, fv: f64) -> f64 {
    MuscleLaw::new(p).inverse_force_velocity(fv)
}

/// Tendon force (N) and fibre velocity dl_ce/dt (m/s) of one MTU (docs/model.md §5.3).
pub fn contraction(
    p: &MuscleParams,
    m: &MtuParams,
    activation: f64,
    l_ce: f64,
    l_mtu: f64,
) -> (f64, f64) {
    MtuLaw::new(p, m).contraction(activation, l_ce, l_mtu)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Muscle;

    fn deg(x: f64) -> f64 {
        x.to_radians()
    }

    /// docs/model.md §4.5 check values: MTU lengths and l_ce0/l_opt at the initial posture.
    #[test]
    fn mtu_lengths_and_levers_match_the_check_values() {
        let p = MuscleParams::default();
        let left = leg_geometry(&p, [deg(85.0), deg(175.0), deg(175.0)]);
        let right = leg_geometry(&p, [deg(90.0), deg(175.0), deg(140.0)]);
        let table = [
            (Muscle::Sol, 0.29807, 0.952, 0.29605, 0.901),
            (Muscle::Ta, 0.28844, 0.807, 0.29086, 0.848),
            (Muscle::Gas, 0.45258, 1.052, 0.44975, 0.995),
            (Muscle::Vas, 0.27571, 0.571, 0.27571, 0.571),
            (Muscle::Ham, 0.38740, 0.774, 0.42161, 1.116),
            (Muscle::Glu, 0.21818, 0.802, 0.24873, 1.079),
            (Muscle::Hfl, 0.20564, 0.960, 0.17509, 0.683),
        ];
        for (m, l_left, n_left, l_right, n_right) in table {
            let mp = p.of(m);
            let i = m.index();
            assert!(
                (left.length[i] - l_left).abs() < 6e-6,
                "{m:?} left {}",
                left.length[i]
            );
            assert!(
                (right.length[i] - l_right).abs() < 6e-6,
                "{m:?} right {}",
                right.length[i]
            );
            assert!(
                ((left.length[i] - mp.l_slack) / mp.l_opt - n_left).abs() < 6e-4,
                "{m:?}"
            );
            assert!(
                ((right.length[i] - mp.l_slack) / mp.l_opt - n_right).abs() < 6e-4,
                "{m:?}"
            );
        }
        let levers = [
            left.ankle_levers[0],
            left.ankle_levers[1],
            left.ankle_levers[2],
            left.knee_levers[1],
            left.knee_levers[0],
            left.knee_levers[2],
        ];
        for (got, want) in levers
            .iter()
            .zip([0.0453, 0.0398, 0.0453, 0.0410, 0.0591, 0.0498])
        {
            assert!((got - want).abs() < 6e-5, "lever {got} vs {want}");
        }
    }

    /// docs/model.md §7.3: which way each muscle turns its joints.
    #[test]
    fn muscle_torque_signs_match_the_sign_conventions() {
        let p = MuscleParams::default();
        let g = leg_geometry(&p, [deg(90.0), deg(160.0), deg(170.0)]);
        let torque = |m: Muscle| {
            let mut f = [0.0; 7];
            f[m.index()] = 1000.0;
            joint_torques(&g, &f)
        };
        let sol = torque(Muscle::Sol);
        assert!(
            sol[0] > 0.0 && sol[1] == 0.0 && sol[2] == 0.0,
            "SOL plantarflexes"
        );
        assert!(torque(Muscle::Ta)[0] < 0.0, "TA dorsiflexes");
        let gas = torque(Muscle::Gas);
        assert!(
            gas[0] > 0.0 && gas[1] < 0.0,
            "GAS plantarflexes and flexes the knee"
        );
        assert!(torque(Muscle::Vas)[1] > 0.0, "VAS extends the knee");
        let ham = torque(Muscle::Ham);
        assert!(
            ham[1] < 0.0 && ham[2] > 0.0,
            "HAM flexes the knee, extends the hip"
        );
        assert!(torque(Muscle::Glu)[2] > 0.0, "GLU extends the hip");
        assert!(torque(Muscle::Hfl)[2] < 0.0, "HFL flexes the hip");
    }

    /// Extending a joint shortens its extensors: the length law and the lever agree in sign.
    #[test]
    fn extensors_shorten_as_their_joint_extends() {
        let p = MuscleParams::default();
        let a = leg_geometry(&p, [deg(90.0), deg(160.0), deg(170.0)]);
        let b = leg_geometry(&p, [deg(91.0), deg(161.0), deg(171.0)]);
        for m in [Muscle::Sol, Muscle::Vas, Muscle::Glu] {
            assert!(b.length[m.index()] < a.length[m.index()], "{m:?}");
        }
        for m in [Muscle::Ta, Muscle::Hfl] {
            assert!(b.length[m.index()] > a.length[m.index()], "{m:?}");
        }
    }

    /// The polynomial is `exp` to rounding over its whole range, and the series is `exp` to a
    /// few rounding errors along a path of small steps (the muscle substeps), `exp` itself on a
    /// fibre's first call and after a larger step.
    #[test]
    fn force_length_series_follows_exp() {
        let max = ForceLengthSeries::<2>::MAX_STEP;
        for i in -1000..=1000 {
            let d = max * f64::from(i) / 1000.0;
            let (taylor, exact) = (exp_taylor6(d), d.exp());
            assert!(
                (taylor - exact).abs() <= 2.0 * f64::EPSILON * exact,
                "d = {d}"
            );
        }
        let mut series = ForceLengthSeries::<2>::default();
        let start = -1.3;
        assert_eq!(series.factor(1, start), start.exp(), "first call");
        let mut e = start;
        for step in [0.01, -0.004, max, -max, 0.0, 0.003, 1e-9] {
            e += step;
            let factor = series.factor(1, e);
            assert!(
                (factor - e.exp()).abs() <= 8.0 * f64::EPSILON * e.exp(),
                "step {step}: {factor} against {}",
                e.exp()
            );
        }
        let jump = e + 2.0 * max;
        assert_eq!(series.factor(1, jump), jump.exp(), "a larger step");
        assert_eq!(
            series.factor(0, -0.2),
            (-0.2f64).exp(),
            "another fibre's first"
        );
    }

    #[test]
    fn force_velocity_and_its_inverse_round_trip() {
        let p = MuscleParams::default();
        for i in 0..=200 {
            let v = -1.0 + i as f64 * 0.01;
            let fv = force_velocity(&p, v);
            assert!(
                (inverse_force_velocity(&p, fv) - v).abs() < 1e-12,
                "v = {v}"
            );
        }
        assert_eq!(force_velocity(&p, 0.0), 1.0);
        assert_eq!(force_velocity(&p, -1.0), 0.0);
        assert!((force_velocity(&p, 1.0) - p.eccentric_n).abs() < 1e-12);
        // The linear continuation is continuous at f_v = N.
        assert!((inverse_force_velocity(&p, p.eccentric_n + 1e-12) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn isometric_equilibrium_has_zero_fibre_velocity() {
        let p = MuscleParams::default();
        let m = *p.of(Muscle::Sol);
        let (a, l_ce) = (0.6, 0.95 * m.l_opt);
        // Tendon force equal to the isometric CE+PE force: f_v = 1 → ṽ = 0.
        let f_iso = a * force_length(&p, 0.95) + parallel_elastic(&p, 0.95);
        let eps = p.tendon_ref_strain * f_iso.sqrt();
        let l_mtu = l_ce + m.l_slack * (1.0 + eps);
        let (force, v) = contraction(&p, &m, a, l_ce, l_mtu);
        assert!(v.abs() < 1e-12, "v = {v}");
        assert!((force - m.f_max * f_iso).abs() < 1e-9);
        // A longer MTU means more tendon force than the fibre holds: it lengthens.
        assert!(contraction(&p, &m, a, l_ce, l_mtu + 1e-4).1 > 0.0);
        assert!(contraction(&p, &m, a, l_ce, l_mtu - 1e-4).1 < 0.0);
    }

    #[test]
    fn tendon_is_slack_at_the_initial_fibre_length() {
        let p = MuscleParams::default();
        let m = *p.of(Muscle::Vas);
        assert_eq!(tendon_force(&p, &m, m.l_slack), 0.0);
        assert!(
            (tendon_force(&p, &m, m.l_slack * (1.0 + p.tendon_ref_strain)) - 1.0).abs() < 1e-12
        );
    }
}
