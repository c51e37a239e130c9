//! Constraints (docs/physics.md §7): prescribed motion by elimination, and joints, attachments, slides
//! and distances held by Lagrange multipliers with Baumgarte stabilization.

mod bilateral;
mod keyframes;
mod multipliers;
mod prescribed;

pub use bilateral::{Constraint, ConstraintKind, Row, MAX_ROW_TERMS};
pub use keyframes::{Interpolation, Keyframes, PathPoint};
pub use multipliers::{Baumgarte, ConstraintSet, ConstraintWorkspace};
pub use prescribed::{Kinematics, Motion, Prescription};
