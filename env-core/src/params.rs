//! Model parameters: immutable, serde-loadable, with the authors' Simulink values as `Default`.
//!
//! Everything here is a constant of the model (docs/model.md §1-§7); nothing
//! here changes while a walker runs. Derived coefficients (thigh split, sheet stiffness, ...) are
//! methods, not stored fields, so a parameter file cannot hold inconsistent copies of them.
//!
//! Units are SI (m, kg, s, N, rad) unless a field's doc says otherwise.

use serde::{Deserialize, Serialize};

use crate::error::ModelError;

/// Gravitational acceleration used throughout GH2010 (docs/model.md §1.1, `g = 9.81`).
pub const GRAVITY: f64 = 9.81;

/// The complete, immutable parameter set of one walker (docs/model.md §1-§7).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Model {
    /// Segment lengths, masses, inertias and the thigh pressure sheet (docs/model.md §1).
    pub body: BodyParams,
    /// Heel/ball ground contact (docs/model.md §2).
    pub ground: GroundParams,
    /// Joint soft limits and the fall ranges (docs/model.md §3).
    pub limits: JointLimitParams,
    /// Muscle-tendon units: geometry and Hill-type dynamics (docs/model.md §4-§5).
    pub muscles: MuscleParams,
    /// The reflex controller: the 27 tunable values plus its fixed structure (docs/model.md §6).
    pub reflex: ReflexParams,
    /// Neural delays, the thigh-load filter and other fixed controller structure (docs/model.md §6.1-§6.3).
    pub controller: ControllerStructure,
    /// Initial posture and speed (docs/model.md §7.1).
    pub initial: InitialConditions,
}

impl Model {
    /// The default parameter set: the authors' Simulink values (docs/model.md).
    pub fn gh2010() -> Self {
        Self::default()
    }

    /// Default model with the reflex values SCONE attributes to the 2010 paper (docs/model.md §6.5 "Paper").
    pub fn gh2010_paper_reflexes() -> Self {
        Self {
            reflex: ReflexParams::paper(),
            ..Self::default()
        }
    }

    /// Parse a parameter file (JSON). Missing fields take their defaults; unknown fields are an error.
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let model: Model =
            serde_json::from_str(text).map_err(|e| ModelError::Parse(e.to_string()))?;
        model.validate()?;
        Ok(model)
    }

    /// Read and validate a parameter file.
    pub fn load(path: &std::path::Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ModelError::Io(format!("{}: {e}", path.display())))?;
        Self::from_json(&text)
    }

    /// Pretty JSON of the whole parameter set.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a Model always serialises")
    }

    /// Check that every parameter is finite and inside its physical range.
    pub fn validate(&self) -> Result<(), ModelError> {
        let positive = [
            ("body.foot_mass", self.body.foot_mass),
            ("body.shank_mass", self.body.shank_mass),
            ("body.thigh_mass", self.body.thigh_mass),
            ("body.hat_mass", self.body.hat_mass),
            ("body.foot_inertia", self.body.foot_inertia),
            ("body.shank_inertia", self.body.shank_inertia),
            ("body.thigh_inertia", self.body.thigh_inertia),
            ("body.hat_inertia", self.body.hat_inertia),
            (
                "body.sheet_ref_compression",
                self.body.sheet_ref_compression,
            ),
            ("body.sheet_v_max", self.body.sheet_v_max),
            ("ground.k_y", self.ground.k_y),
            ("ground.v_y_max", self.ground.v_y_max),
            ("ground.k_x", self.ground.k_x),
            ("ground.v_x_max", self.ground.v_x_max),
            ("limits.stiffness", self.limits.stiffness),
            ("limits.w_max", self.limits.w_max),
            ("muscles.tau", self.muscles.tau),
            ("muscles.width", self.muscles.width),
            ("muscles.tendon_ref_strain", self.muscles.tendon_ref_strain),
            (
                "controller.load_filter_tau",
                self.controller.load_filter_tau,
            ),
            ("controller.delta_th_ref", self.controller.delta_th_ref),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::OutOfRange(format!(
                    "{name} = {v} must be finite and > 0"
                )));
            }
        }
        for (name, v) in [
            ("controller.delays.long", self.controller.delays.long),
            ("controller.delays.mid", self.controller.delays.mid),
            ("controller.delays.short", self.controller.delays.short),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(ModelError::OutOfRange(format!(
                    "{name} = {v} s must be in [0, 1]"
                )));
            }
        }
        if !(self.body.sheet_position > 0.0 && self.body.sheet_position < 1.0) {
            return Err(ModelError::OutOfRange(format!(
                "body.sheet_position = {} must be in (0, 1)",
                self.body.sheet_position
            )));
        }
        for (i, m) in self.muscles.mtu.iter().enumerate() {
            for (what, v) in [
                ("f_max", m.f_max),
                ("l_opt", m.l_opt),
                ("v_max", m.v_max),
                ("l_slack", m.l_slack),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ModelError::OutOfRange(format!(
                        "muscles.mtu[{i}] ({}).{what} = {v} must be finite and > 0",
                        Muscle::ALL[i].name()
                    )));
                }
            }
        }
        if !(self.initial.speed.is_finite() && self.initial.speed.abs() < 10.0) {
            return Err(ModelError::OutOfRange(format!(
                "initial.speed = {} m/s must be finite and below 10 m/s",
                self.initial.speed
            )));
        }
        self.reflex.validate()
    }
}

/// Segment parameters (docs/model.md §1.2-§1.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BodyParams {
    /// Foot mass, each (kg).
    pub foot_mass: f64,
    /// Shank mass, each (kg).
    pub shank_mass: f64,
    /// Nominal thigh mass before the sheet split, each (kg).
    pub thigh_mass: f64,
    /// Head-arms-trunk mass (kg).
    pub hat_mass: f64,
    /// Foot inertia about its COM (kg m²).
    pub foot_inertia: f64,
    /// Shank inertia about its COM (kg m²).
    pub shank_inertia: f64,
    /// Nominal thigh inertia about its COM, before the split (kg m²).
    pub thigh_inertia: f64,
    /// HAT inertia about its COM (kg m²); 3.0 for the 2D model (docs/model.md §1.2).
    pub hat_inertia: f64,
    /// Heel-to-ball length (m).
    pub foot_length: f64,
    /// Ankle position behind the ball along the foot line (m).
    pub ankle_to_ball: f64,
    /// Foot COM behind the ball (m).
    pub foot_com_to_ball: f64,
    /// Shank length ankle to knee (m).
    pub shank_length: f64,
    /// Shank COM above the ankle (m).
    pub shank_com: f64,
    /// Thigh length knee to hip (m).
    pub thigh_length: f64,
    /// Nominal thigh COM above the knee (m); split as docs/model.md §1.3.
    pub thigh_com: f64,
    /// HAT COM above the hip along the trunk axis (m).
    pub hat_com: f64,
    /// Sheet position as a fraction of the thigh length from the knee, `ThPos` (docs/model.md §1.3).
    pub sheet_position: f64,
    /// Sheet compression under the HAT weight, `DeltaThRef` (m); sets the sheet stiffness.
    pub sheet_ref_compression: f64,
    /// Sheet relaxation speed `v_p,max` (m/s).
    pub sheet_v_max: f64,
    /// How the leg-load sensor is realised (docs/model.md §1.3, §6.3).
    pub thigh: ThighModel,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            foot_mass: 1.25,
            shank_mass: 3.5,
            thigh_mass: 8.5,
            hat_mass: 53.5,
            foot_inertia: 0.005,
            shank_inertia: 0.05,
            thigh_inertia: 0.15,
            hat_inertia: 3.0,
            foot_length: 0.20,
            ankle_to_ball: 0.16,
            foot_com_to_ball: 0.14,
            shank_length: 0.50,
            shank_com: 0.30,
            thigh_length: 0.50,
            thigh_com: 0.30,
            hat_com: 0.35,
            sheet_position: 0.8,
            sheet_ref_compression: 0.005,
            sheet_v_max: 0.5,
            thigh: ThighModel::PressureSheet,
        }
    }
}

impl BodyParams {
    /// Total body mass (kg); 80 kg by default (docs/model.md §11).
    pub fn total_mass(&self) -> f64 {
        2.0 * (self.foot_mass + self.shank_mass + self.thigh_mass) + self.hat_mass
    }
    /// Thigh-low (knee side) mass `m_T·ThPos` (docs/model.md §1.3).
    pub fn thigh_low_mass(&self) -> f64 {
        self.thigh_mass * self.sheet_position
    }
    /// Thigh-high (hip side) mass `m_T·(1 − ThPos)`.
    pub fn thigh_high_mass(&self) -> f64 {
        self.thigh_mass * (1.0 - self.sheet_position)
    }
    /// Thigh-low COM above the knee, `thigh_com·ThPos`.
    pub fn thigh_low_com(&self) -> f64 {
        self.thigh_com * self.sheet_position
    }
    /// Thigh-high COM measured from the hip toward the knee (0.04 m by default).
    pub fn thigh_high_com_from_hip(&self) -> f64 {
        let sheet_to_hip = self.thigh_length * (1.0 - self.sheet_position);
        sheet_to_hip - self.thigh_com * (1.0 - self.sheet_position)
    }
    /// Thigh-low inertia `I_T·ThPos³`.
    pub fn thigh_low_inertia(&self) -> f64 {
        self.thigh_inertia * self.sheet_position.powi(3)
    }
    /// Thigh-high inertia `I_T·(1 − ThPos)³`.
    pub fn thigh_high_inertia(&self) -> f64 {
        self.thigh_inertia * (1.0 - self.sheet_position).powi(3)
    }
    /// Knee-to-sheet distance (m), 0.4 by default.
    pub fn knee_to_sheet(&self) -> f64 {
        self.thigh_length * self.sheet_position
    }
    /// Sheet stiffness `k_p = m_HAT·g/ΔTh_ref` (N/m), 104,967 by default (docs/model.md §1.3).
    pub fn sheet_stiffness(&self) -> f64 {
        self.hat_mass * GRAVITY / self.sheet_ref_compression
    }
}

/// Which mechanism provides the leg-load signal of the stance reflexes (docs/model.md §1.3, §6.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThighModel {
    /// The authors' prismatic "pressure sheet" in each thigh (11 DOF); the load is the sheet
    /// compression. Default, as in the Simulink model.
    #[default]
    PressureSheet,
    /// Rigid thighs (9 DOF) with the split mass distribution kept; the load is the constraint
    /// force conjugate to the locked sheet coordinate divided by `k_p` (so it reads as an
    /// equivalent compression). UNVERIFIED substitute (docs/model.md §6.3, §8.5): in no source.
    RigidThigh,
}

/// Ground contact constants (docs/model.md §2.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundParams {
    /// Vertical stiffness `k_gy` (N/m): body weight over 1 cm.
    pub k_y: f64,
    /// Vertical relaxation speed `v_gy_max` (m/s).
    pub v_y_max: f64,
    /// Horizontal stiction stiffness `k_gx` (N/m): body weight over 10 cm.
    pub k_x: f64,
    /// Horizontal relaxation speed `v_gx_max` (m/s).
    pub v_x_max: f64,
    /// Sliding friction coefficient.
    pub mu_slide: f64,
    /// Stiction limit coefficient (stick → slide).
    pub mu_stick: f64,
    /// Slide → stick velocity threshold (m/s).
    pub v_limit: f64,
}

impl Default for GroundParams {
    fn default() -> Self {
        Self {
            k_y: 78_480.0,
            v_y_max: 0.03,
            k_x: 7_848.0,
            v_x_max: 0.03,
            mu_slide: 0.8,
            mu_stick: 0.9,
            v_limit: 0.01,
        }
    }
}

/// Joint soft limits and fall ranges (docs/model.md §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointLimitParams {
    /// Ankle dorsiflexion limit (rad), 70°.
    pub ankle_low: f64,
    /// Ankle plantarflexion limit (rad), 130°.
    pub ankle_up: f64,
    /// Knee hyperextension limit (rad), 175°.
    pub knee_up: f64,
    /// Hip hyperextension limit (rad), 230°.
    pub hip_up: f64,
    /// Limit stiffness `c_jointstop` (N m/rad): 0.3 N m/deg.
    pub stiffness: f64,
    /// Limit relaxation speed `w_max_jointstop` (rad/s): 1 deg/s.
    pub w_max: f64,
    /// Allowed ankle interval (rad) before the run counts as a fall, [30°, 170°] (docs/model.md §3.3).
    pub ankle_range: [f64; 2],
    /// Allowed knee interval (rad), [40°, 185°].
    pub knee_range: [f64; 2],
    /// Allowed hip interval (rad), [10°, 260°].
    pub hip_range: [f64; 2],
}

impl Default for JointLimitParams {
    fn default() -> Self {
        let d = f64::to_radians;
        Self {
            ankle_low: d(70.0),
            ankle_up: d(130.0),
            knee_up: d(175.0),
            hip_up: d(230.0),
            stiffness: 0.3 * 180.0 / std::f64::consts::PI,
            w_max: d(1.0),
            ankle_range: [d(30.0), d(170.0)],
            knee_range: [d(40.0), d(185.0)],
            hip_range: [d(10.0), d(260.0)],
        }
    }
}

/// The seven muscle-tendon units of one leg (docs/model.md §4-§5), in the order used everywhere.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Muscle {
    /// Soleus: uniarticular ankle plantarflexor.
    Sol,
    /// Tibialis anterior: ankle dorsiflexor.
    Ta,
    /// Gastrocnemius: biarticular ankle plantarflexor and knee flexor.
    Gas,
    /// Vasti: knee extensor.
    Vas,
    /// Hamstrings: biarticular hip extensor and knee flexor.
    Ham,
    /// Gluteus: hip extensor.
    Glu,
    /// Hip flexors.
    Hfl,
}

impl Muscle {
    /// All seven, in index order.
    pub const ALL: [Muscle; 7] = [
        Muscle::Sol,
        Muscle::Ta,
        Muscle::Gas,
        Muscle::Vas,
        Muscle::Ham,
        Muscle::Glu,
        Muscle::Hfl,
    ];
    /// Number of MTUs per leg.
    pub const COUNT: usize = 7;
    /// Index into per-leg muscle arrays.
    pub const fn index(self) -> usize {
        self as usize
    }
    /// Upper-case short name (`SOL`, `TA`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Muscle::Sol => "SOL",
            Muscle::Ta => "TA",
            Muscle::Gas => "GAS",
            Muscle::Vas => "VAS",
            Muscle::Ham => "HAM",
            Muscle::Glu => "GLU",
            Muscle::Hfl => "HFL",
        }
    }
}

/// One MTU's own constants (docs/model.md §5.2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MtuParams {
    /// Maximum isometric force (N).
    pub f_max: f64,
    /// Optimal fibre length (m).
    pub l_opt: f64,
    /// Maximum contraction speed (l_opt/s).
    pub v_max: f64,
    /// Tendon slack length (m).
    pub l_slack: f64,
}

/// A variable-lever attachment at the ankle or knee: `r(φ) = r0·cos(φ − φ_max)` (docs/model.md §4.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableLever {
    /// Maximum lever arm (m).
    pub r0: f64,
    /// Angle of maximum lever (rad).
    pub phi_max: f64,
    /// Reference angle where the length contribution is zero (rad).
    pub phi_ref: f64,
    /// Pennation/compliance factor ρ.
    pub rho: f64,
}

/// A constant-lever attachment at the hip (docs/model.md §4.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantLever {
    /// Lever arm (m).
    pub r0: f64,
    /// Reference angle (rad).
    pub phi_ref: f64,
    /// Pennation/compliance factor ρ.
    pub rho: f64,
}

/// Attachment table (docs/model.md §4.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Attachments {
    /// SOL at the ankle.
    pub sol: VariableLever,
    /// TA at the ankle.
    pub ta: VariableLever,
    /// GAS at the ankle.
    pub gas_ankle: VariableLever,
    /// GAS at the knee.
    pub gas_knee: VariableLever,
    /// VAS at the knee.
    pub vas: VariableLever,
    /// HAM at the knee.
    pub ham_knee: VariableLever,
    /// HAM at the hip.
    pub ham_hip: ConstantLever,
    /// GLU at the hip.
    pub glu: ConstantLever,
    /// HFL at the hip.
    pub hfl: ConstantLever,
}

impl Default for Attachments {
    fn default() -> Self {
        let d = f64::to_radians;
        let var = |r0, phi_max, phi_ref, rho| VariableLever {
            r0,
            phi_max: d(phi_max),
            phi_ref: d(phi_ref),
            rho,
        };
        let con = |r0, phi_ref, rho| ConstantLever {
            r0,
            phi_ref: d(phi_ref),
            rho,
        };
        Self {
            sol: var(0.05, 110.0, 80.0, 0.5),
            ta: var(0.04, 80.0, 110.0, 0.7),
            gas_ankle: var(0.05, 110.0, 80.0, 0.7),
            gas_knee: var(0.05, 140.0, 165.0, 0.7),
            vas: var(0.06, 165.0, 125.0, 0.7),
            ham_knee: var(0.05, 180.0, 180.0, 0.7),
            ham_hip: con(0.08, 155.0, 0.7),
            glu: con(0.10, 150.0, 0.5),
            hfl: con(0.10, 180.0, 0.5),
        }
    }
}

/// Hill-type muscle constants (docs/model.md §5.1-§5.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MuscleParams {
    /// Excitation-contraction time constant τ (s).
    pub tau: f64,
    /// Initial activation `preA`.
    pub initial_activation: f64,
    /// Force-length width w (l_opt).
    pub width: f64,
    /// Force remaining at |l̃ − 1| = w.
    pub c: f64,
    /// Eccentric force enhancement N (f_v at ṽ = +1).
    pub eccentric_n: f64,
    /// Force-velocity curvature K.
    pub curvature_k: f64,
    /// Tendon reference strain ε_ref at F_max.
    pub tendon_ref_strain: f64,
    /// Per-MTU constants in [`Muscle::ALL`] order.
    pub mtu: [MtuParams; 7],
    /// Lever-arm and length laws.
    pub attachments: Attachments,
}

impl Default for MuscleParams {
    fn default() -> Self {
        let m = |f_max, l_opt, v_max, l_slack| MtuParams {
            f_max,
            l_opt,
            v_max,
            l_slack,
        };
        Self {
            tau: 0.01,
            initial_activation: 0.01,
            width: 0.56,
            c: 0.05,
            eccentric_n: 1.5,
            curvature_k: 5.0,
            tendon_ref_strain: 0.04,
            mtu: [
                m(4000.0, 0.04, 6.0, 0.26),
                m(800.0, 0.06, 12.0, 0.24),
                m(1500.0, 0.05, 12.0, 0.40),
                m(6000.0, 0.08, 12.0, 0.23),
                m(3000.0, 0.10, 12.0, 0.31),
                m(1500.0, 0.11, 12.0, 0.13),
                m(2000.0, 0.11, 12.0, 0.10),
            ],
            attachments: Attachments::default(),
        }
    }
}

impl MuscleParams {
    /// Constants of one MTU.
    pub fn of(&self, m: Muscle) -> &MtuParams {
        &self.mtu[m.index()]
    }
}

/// Neural transport delays (docs/model.md §6.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NeuralDelays {
    /// `LongDelay`, ankle muscles (s).
    pub long: f64,
    /// `MidDelay`, knee muscles and the stance flag (s).
    pub mid: f64,
    /// `ShortDelay`, hip muscles, trunk and load (s).
    pub short: f64,
}

impl Default for NeuralDelays {
    fn default() -> Self {
        Self {
            long: 0.020,
            mid: 0.010,
            short: 0.005,
        }
    }
}

/// Controller structure that the 27 tunable values do not cover (docs/model.md §6.1-§6.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerStructure {
    /// Transport delays.
    pub delays: NeuralDelays,
    /// Time constant of the thigh-load low-pass filter (s), 20 ms.
    pub load_filter_tau: f64,
    /// Sheet compression that reads as one HAT weight, `DeltaThRef` (m): L = s̃/ΔTh_ref.
    pub delta_th_ref: f64,
    /// GLU factor on the stance balance signal, hard-coded 0.7 in the Simulink (docs/model.md §6.4).
    /// The paper's treatment is UNVERIFIED; 0.7 is the documented default.
    pub glu_stance_factor: f64,
    /// Lower bound of every stimulation after the final saturation (docs/model.md §6.4).
    pub min_stimulation: f64,
}

impl Default for ControllerStructure {
    fn default() -> Self {
        Self {
            delays: NeuralDelays::default(),
            load_filter_tau: 0.02,
            delta_th_ref: 0.005,
            glu_stance_factor: 0.7,
            min_stimulation: 0.01,
        }
    }
}

/// Defines [`ReflexParams`] and its flat named view from one table, so that field names,
/// defaults, the "paper" column and the bounds cannot drift apart.
macro_rules! reflex_params {
    ($( $idx:literal $field:ident $simulink:literal default $def:expr, paper $paper:expr, bounds [$lo:expr, $hi:expr] ; $doc:literal )*) => {
        /// The 27 tunable reflex control values of GH2010 (docs/model.md §6.5), in the index order of
        /// the authors' parameterised Simulink copy (docs/model.md §6.5). Force gains are stored normalised by the muscle's
        /// F_max (the Simulink's `1.2/F_max` is stored as 1.2), so every value is dimensionless
        /// except angles (rad) and the trunk rate gain (s/rad).
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct ReflexParams {
            $( #[doc = $doc] pub $field: f64, )*
        }

        impl Default for ReflexParams {
            fn default() -> Self {
                Self { $( $field: $def, )* }
            }
        }

        impl ReflexParams {
            /// Number of tunable reflex values.
            pub const COUNT: usize = 27;
            /// Field names in flat-vector order.
            pub const NAMES: [&'static str; 27] = [$( stringify!($field), )*];
            /// The Simulink variable names, for cross-reference with docs/model.md §6.5.
            pub const SIMULINK_NAMES: [&'static str; 27] = [$( $simulink, )*];
            /// Index of each value in the parameterised Simulink copy's 27-vector (1-based, as in docs/model.md §6.5).
            pub const SPEC_INDEX: [usize; 27] = [$( $idx, )*];
            /// Lower and upper bounds for optimisers and RL (a design choice: a physically
            /// meaningful range around the default, documented per value in `NAMES` order).
            pub const BOUNDS: [[f64; 2]; 27] = [$( [$lo, $hi], )*];

            /// The values SCONE attributes to the 2010 paper (docs/model.md §6.5 "Paper" column).
            pub fn paper() -> Self {
                Self { $( $field: $paper, )* }
            }

            /// Flat view in `NAMES` order.
            pub fn to_vec(&self) -> Vec<f64> {
                vec![$( self.$field, )*]
            }

            /// Mutable references in `NAMES` order (used by the flat setters).
            fn fields_mut(&mut self) -> [&mut f64; 27] {
                [$( &mut self.$field, )*]
            }
        }
    };
}

reflex_params! {
    1  s0_sol "PreStimSOL" default 0.01, paper 0.01, bounds [0.0, 1.0]; "SOL pre-stimulation in stance (and swing)."
    2  s0_ta "PreStimTA" default 0.01, paper 0.01, bounds [0.0, 1.0]; "TA pre-stimulation."
    3  s0_gas "PreStimGAS" default 0.01, paper 0.01, bounds [0.0, 1.0]; "GAS pre-stimulation."
    4  s0_vas "PreStimVAS" default 0.08, paper 0.09, bounds [0.0, 1.0]; "VAS pre-stimulation in stance."
    5  g_sol "GainSOL" default 1.2, paper 1.2, bounds [0.0, 5.0]; "SOL positive force feedback, ×F/F_max,SOL."
    6  g_sol_ta "GainSOLTA" default 0.4, paper 0.3, bounds [0.0, 5.0]; "SOL force inhibition of TA in stance, ×F_SOL/F_max,SOL."
    7  g_ta "GainTA" default 1.1, paper 1.1, bounds [0.0, 5.0]; "TA length feedback (stance and swing)."
    8  l_off_ta "LceOffsetTA" default 0.72, paper 0.71, bounds [0.3, 1.5]; "TA length offset (l_opt)."
    9  g_gas "GainGAS" default 1.1, paper 1.1, bounds [0.0, 5.0]; "GAS positive force feedback, ×F/F_max,GAS."
    10 g_vas "GainVAS" default 1.2, paper 1.15, bounds [0.0, 5.0]; "VAS positive force feedback, ×F/F_max,VAS."
    11 k_knee_overext "GainKneOverExt" default 2.0, paper 2.0, bounds [0.0, 10.0]; "Knee-hyperextension inhibition of VAS (1/rad)."
    12 knee_offset "KneePh23Offset" default 170.0_f64.to_radians(), paper 170.0_f64.to_radians(), bounds [2.6, std::f64::consts::PI]; "Knee angle above which the inhibition acts (rad)."
    13 delta_s "K_swing" default 0.25, paper 0.25, bounds [0.0, 1.0]; "Swing initiation ΔS in the trailing leg (HFL +, GLU −)."
    14 s0_hfl "PreStimHFL" default 0.01, paper 0.01, bounds [0.0, 1.0]; "HFL pre-stimulation in swing."
    15 s0_ham "PreStimHAM" default 0.01, paper 0.01, bounds [0.0, 1.0]; "HAM pre-stimulation in swing."
    16 s0_glu "PreStimGLU" default 0.01, paper 0.01, bounds [0.0, 1.0]; "GLU pre-stimulation in swing."
    17 l_off_hfl "LceOffsetHFL" default 0.65, paper 0.60, bounds [0.3, 1.5]; "HFL length offset (l_opt)."
    18 g_hfl "GainHFL" default 0.5, paper 0.35, bounds [0.0, 5.0]; "HFL length feedback in swing."
    19 k_lean "GainDeltaTheta" default 1.1459, paper 1.15, bounds [0.0, 5.0]; "Take-off trunk lean gain on HFL (1/rad), 2 %/deg."
    20 l_off_ham "LceOffsetHAM" default 0.85, paper 0.85, bounds [0.3, 1.5]; "HAM length offset for the HAM→HFL inhibition (l_opt)."
    21 g_ham_hfl "GainHAMHFL" default 4.0, paper 4.0, bounds [0.0, 20.0]; "HAM length inhibition of HFL in swing."
    22 g_ham "GainHAM" default 0.65, paper 0.65, bounds [0.0, 5.0]; "HAM positive force feedback in swing, ×F/F_max,HAM."
    23 g_glu "GainGLU" default 0.5, paper 0.4, bounds [0.0, 5.0]; "GLU positive force feedback in swing, ×F/F_max,GLU."
    24 k_p "PosGainGG" default 1.9099, paper 1.91, bounds [0.0, 10.0]; "Trunk PD position gain k_p (1/rad), 1/(30°)."
    25 k_d "SpeedGainGG" default 0.2, paper 0.25, bounds [0.0, 2.0]; "Trunk PD rate gain k_d (s/rad)."
    26 s0_bal "PreStimGG" default 0.05, paper 0.05, bounds [0.0, 1.0]; "Stance pre-stimulation S0_BAL of HAM/GLU/HFL (times the load)."
    27 theta_ref "Theta0" default 6.0_f64.to_radians(), paper 0.105, bounds [-0.3, 0.5]; "Trunk lean reference θ_ref (rad, forward positive)."
}

/// The 12 hip-muscle control parameters of docs/model.md §9.4: the set the CMA-ES optimises by
/// default and the RL env's reflex action mode controls by default (so a constant reflex action
/// is one CMA-ES candidate). Here, beside [`ReflexParams::NAMES`], because both use it
/// (stance: k_p, k_d, θ_ref, S0_BAL, ΔS; swing: G_HFL, l_off,HFL, k_lean, G_HAMHFL, l_off,HAM,
/// G_HAM, G_GLU). **UNVERIFIED**: docs/model.md §9.4's most plausible reading of the paper's "12 model
/// control parameters", which the paper does not list.
pub const HIP_PARAMETERS: [&str; 12] = [
    "k_p",
    "k_d",
    "theta_ref",
    "s0_bal",
    "delta_s",
    "g_hfl",
    "l_off_hfl",
    "k_lean",
    "g_ham_hfl",
    "l_off_ham",
    "g_ham",
    "g_glu",
];

impl ReflexParams {
    /// Position of a named value in the flat vector.
    pub fn index_of(name: &str) -> Result<usize, ModelError> {
        Self::NAMES.iter().position(|n| *n == name).ok_or_else(|| {
            ModelError::UnknownParameter(format!("{name:?} is not one of {:?}", Self::NAMES))
        })
    }

    /// Read a value by name.
    pub fn get(&self, name: &str) -> Result<f64, ModelError> {
        Ok(self.to_vec()[Self::index_of(name)?])
    }

    /// Set a value by name, checking finiteness and bounds.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ModelError> {
        let i = Self::index_of(name)?;
        check_bounds(i, value)?;
        *self.fields_mut()[i] = value;
        Ok(())
    }

    /// Build from a flat vector in `NAMES` order, checking length, finiteness and bounds.
    pub fn from_slice(values: &[f64]) -> Result<Self, ModelError> {
        if values.len() != Self::COUNT {
            return Err(ModelError::Shape(format!(
                "reflex vector has {} values, expected {}",
                values.len(),
                Self::COUNT
            )));
        }
        let mut p = Self::default();
        for (i, (slot, v)) in p.fields_mut().into_iter().zip(values).enumerate() {
            check_bounds(i, *v)?;
            *slot = *v;
        }
        Ok(p)
    }

    /// Check every value against its bounds.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.to_vec()
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| check_bounds(i, *v))
    }
}

fn check_bounds(i: usize, v: f64) -> Result<(), ModelError> {
    let [lo, hi] = ReflexParams::BOUNDS[i];
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ModelError::OutOfRange(format!(
            "reflex.{} = {v} is outside [{lo}, {hi}]",
            ReflexParams::NAMES[i]
        )))
    }
}

/// Initial conditions (docs/model.md §7.1). Angles are the joint angles of docs/model.md §1.4 (rad).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialConditions {
    /// Forward speed of every body at t = 0 (m/s).
    pub speed: f64,
    /// Left (stance) leg: ankle, knee, hip (rad).
    pub left: [f64; 3],
    /// Right (swing) leg: ankle, knee, hip (rad).
    pub right: [f64; 3],
}

impl Default for InitialConditions {
    fn default() -> Self {
        let d = f64::to_radians;
        Self {
            speed: 1.3,
            left: [d(85.0), d(175.0), d(175.0)],
            right: [d(90.0), d(175.0), d(140.0)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_through_json() {
        let m = Model::default();
        let back = Model::from_json(&m.to_json()).unwrap();
        assert_eq!(m, back);
    }

    #[test]
    fn unknown_field_is_rejected() {
        let err = Model::from_json(r#"{"reflex": {"g_sool": 1.0}}"#).unwrap_err();
        assert!(err.to_string().contains("g_sool"), "{err}");
    }

    #[test]
    fn flat_view_round_trips_and_checks_bounds() {
        let p = ReflexParams::paper();
        assert_eq!(ReflexParams::from_slice(&p.to_vec()).unwrap(), p);
        let mut v = p.to_vec();
        v[4] = f64::NAN;
        assert!(ReflexParams::from_slice(&v).is_err());
        assert!(ReflexParams::from_slice(&v[..3]).is_err());
        let mut q = ReflexParams::default();
        q.set("g_sol", 2.0).unwrap();
        assert_eq!(q.g_sol, 2.0);
        assert!(q.set("g_sol", 99.0).is_err());
        assert!(q.set("nope", 1.0).is_err());
    }

    #[test]
    fn defaults_lie_inside_their_bounds() {
        ReflexParams::default().validate().unwrap();
        ReflexParams::paper().validate().unwrap();
        assert_eq!(ReflexParams::SPEC_INDEX, core::array::from_fn(|i| i + 1));
    }
}
