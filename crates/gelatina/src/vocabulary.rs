//! The names users give to the engine's choices, defined once: the bindings parse them here and
//! export the lists (`gelatina._core.VOCABULARIES`), which the Python layer and the scene file
//! use for their checks and messages. The enums' `from_name` and `name` live here too, so that
//! the modules defining the enums do not depend on this one (which depends on them).

use crate::collision::ImpactResponse;
use crate::constraint::Interpolation;
use crate::error::{GelatinaError, Result};
use crate::integrator::{IntegratorKind, LinearSolverKind};
use crate::mass::{MassKind, MassSolveMethod};
use crate::material::MATERIAL_NAMES;

/// Time integrators.
pub const INTEGRATORS: [(&str, IntegratorKind); 5] = [
    ("rkf45", IntegratorKind::Rkf45),
    ("dopri5", IntegratorKind::Dopri5),
    ("implicit-euler", IntegratorKind::ImplicitEuler),
    ("bdf2", IntegratorKind::Bdf2),
    ("tr-bdf2", IntegratorKind::TrBdf2),
];
/// How implicit methods solve Newton's linear systems.
pub const LINEAR_SOLVERS: [(&str, LinearSolverKind); 3] =
    [("auto", LinearSolverKind::Auto), ("cholesky", LinearSolverKind::Cholesky), ("pcg", LinearSolverKind::Pcg)];
/// Interpolations of keyframed paths.
pub const INTERPOLATIONS: [(&str, Interpolation); 2] = [("linear", Interpolation::Linear), ("smooth", Interpolation::Smooth)];
/// How a body's impacts act.
pub const IMPACTS: [(&str, ImpactResponse); 2] = [("vertex", ImpactResponse::Vertex), ("rigid", ImpactResponse::Rigid)];
/// Mass matrices.
pub const MASS_KINDS: [(&str, MassKind); 2] = [("consistent", MassKind::Consistent), ("lumped", MassKind::Lumped)];
/// How the consistent mass is solved.
pub const MASS_SOLVERS: [(&str, MassSolveMethod); 3] =
    [("auto", MassSolveMethod::Auto), ("cholesky", MassSolveMethod::Cholesky), ("chebyshev", MassSolveMethod::Chebyshev)];

/// The choice named `name` in `table`; the error says `what` and lists the valid names.
pub fn parse<T: Copy>(what: &str, name: &str, table: &[(&str, T)]) -> Result<T> {
    table.iter().find(|(n, _)| *n == name).map(|&(_, v)| v).ok_or_else(|| {
        let valid: Vec<String> = table.iter().map(|(n, _)| format!("'{n}'")).collect();
        GelatinaError::InvalidArgument(format!("{what} = '{name}' is invalid: use {}", valid.join(", ")))
    })
}

/// The name of `value` in `table`.
pub fn name_of<T: Copy + PartialEq>(value: T, table: &[(&'static str, T)]) -> &'static str {
    table.iter().find(|(_, v)| *v == value).map(|(n, _)| *n).expect("every variant is named in its table")
}

impl IntegratorKind {
    /// Parses a name of [`INTEGRATORS`].
    pub fn from_name(name: &str) -> Result<Self> {
        parse("integrator", name, &INTEGRATORS)
    }

    /// The canonical name.
    pub fn name(self) -> &'static str {
        name_of(self, &INTEGRATORS)
    }
}

impl LinearSolverKind {
    /// Parses a name of [`LINEAR_SOLVERS`].
    pub fn from_name(name: &str) -> Result<Self> {
        parse("linear_solver", name, &LINEAR_SOLVERS)
    }

    /// The canonical name.
    pub fn name(self) -> &'static str {
        name_of(self, &LINEAR_SOLVERS)
    }
}

impl Interpolation {
    /// Parses a name of [`INTERPOLATIONS`].
    pub fn from_name(name: &str) -> Result<Self> {
        parse("interpolation", name, &INTERPOLATIONS)
    }
}

/// Every vocabulary by the name the Python layer uses, with its names in order.
pub fn all() -> Vec<(&'static str, Vec<&'static str>)> {
    fn names<T>(table: &[(&'static str, T)]) -> Vec<&'static str> {
        table.iter().map(|(n, _)| *n).collect()
    }
    vec![
        ("integrators", names(&INTEGRATORS)),
        ("linear_solvers", names(&LINEAR_SOLVERS)),
        ("interpolations", names(&INTERPOLATIONS)),
        ("impacts", names(&IMPACTS)),
        ("mass_kinds", names(&MASS_KINDS)),
        ("mass_solvers", names(&MASS_SOLVERS)),
        ("materials", MATERIAL_NAMES.to_vec()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_list_the_valid_ones() {
        assert_eq!(parse("integrator", "dopri5", &INTEGRATORS).unwrap(), IntegratorKind::Dopri5);
        assert_eq!(name_of(MassSolveMethod::Chebyshev, &MASS_SOLVERS), "chebyshev");
        let e = parse("mass", "heavy", &MASS_KINDS).unwrap_err().to_string();
        assert!(e.contains("'heavy'") && e.contains("'consistent', 'lumped'"), "{e}");
    }
}
