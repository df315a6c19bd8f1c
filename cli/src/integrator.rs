//! The integration flags shared by every command that simulates (`--scheme`, `--step`,
//! `--substeps`, `--muscle-substeps`; docs/model.md §8).

use clap::ValueEnum;
use env_core::sim::integrator::Scheme;
use env_core::SimOptions;

/// The `--scheme` values.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SchemeArg {
    /// Semi-implicit Euler at 20 µs (`SimOptions::fine()`, the fine scheme).
    SemiImplicitEuler,
    /// Classical RK4 (the reference oracle).
    Rk4,
    /// Multirate: macro step `--step`, `--substeps` contact substeps (the default scheme).
    Multirate,
}

/// Integration options shared by every command that simulates.
#[derive(clap::Args, Debug)]
pub struct IntegratorArgs {
    /// Integration scheme (default: multirate, 1 ms / 20 contact (5 in a quiet step) / 8 muscle substeps, `SimOptions::default()`).
    #[arg(long, value_enum)]
    pub scheme: Option<SchemeArg>,
    /// Integration (macro) step (s); the scheme's default if absent.
    #[arg(long)]
    pub step: Option<f64>,
    /// Contact substeps per step of the multirate scheme (default 20).
    #[arg(long)]
    pub substeps: Option<u32>,
    /// Muscle substeps per step of the multirate scheme (default 8).
    #[arg(long)]
    pub muscle_substeps: Option<u32>,
    /// Contact substeps of a quiet step of the multirate scheme (every active contact point
    /// sticking and loaded; default 5, 20 elsewhere); the value of `--substeps` turns the
    /// distinction off.
    #[arg(long)]
    pub quiet_substeps: Option<u32>,
}

impl IntegratorArgs {
    /// The simulation options these flags select.
    pub fn options(&self) -> SimOptions {
        let mut options = match self.scheme {
            None => SimOptions::default(),
            Some(SchemeArg::Rk4) => SimOptions::reference(),
            Some(SchemeArg::SemiImplicitEuler) => SimOptions::fine(),
            Some(SchemeArg::Multirate) => SimOptions::multirate(),
        };
        if let Some(step) = self.step {
            options.step = step;
        }
        if let Scheme::Multirate {
            substeps,
            muscle_substeps,
            quiet_substeps,
        } = options.scheme
        {
            options.scheme = Scheme::Multirate {
                substeps: self.substeps.unwrap_or(substeps),
                muscle_substeps: self.muscle_substeps.unwrap_or(muscle_substeps),
                quiet_substeps: self.quiet_substeps.or(quiet_substeps),
            };
        }
        options
    }
}
