//! The vocabulary of contact, a leaf of the collision module: how two surfaces interact
//! (friction, restitution), a body's own coefficients and how its impacts act, and the rules that
//! combine a body's coefficients with a collider's or another body's.

/// How a body's impacts are resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ImpactResponse {
    /// Impulses on the touching vertices through the mass matrix (the paper's; the default).
    #[default]
    Vertex,
    /// Impulses on the body's rigid motion (for stiff bodies; see `rigid_impact.rs`).
    Rigid,
}

/// How two surfaces in contact interact (the default, all zero, is a placeholder a checkpoint's
/// load overwrites).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactMaterial {
    /// Static friction coefficient μ_s: a contact sticks while |f_t| ≤ μ_s f_n.
    pub static_friction: f64,
    /// Kinetic friction coefficient μ_k: a sliding contact feels μ_k f_n against its slip.
    pub kinetic_friction: f64,
    /// Coefficient of restitution e in [0, 1]: normal speed after an impact is e times before.
    pub restitution: f64,
}

/// A body's own contact coefficients; each one left out takes the collider's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyContact {
    /// Friction coefficient (static and kinetic alike).
    pub friction: Option<f64>,
    /// Coefficient of restitution.
    pub restitution: Option<f64>,
    /// Whether impacts act on the touching vertices or on the body's rigid motion.
    pub impact: ImpactResponse,
}

/// Friction between two bodies when neither gives its own (as a plane's default).
pub const DEFAULT_BODY_FRICTION: f64 = 0.5;

impl BodyContact {
    /// The material between two bodies: friction by the geometric mean of those given (one
    /// given is used alone; none, [`DEFAULT_BODY_FRICTION`]), restitution the larger given (none,
    /// zero).
    pub fn between(a: BodyContact, b: BodyContact) -> ContactMaterial {
        let friction = match (a.friction, b.friction) {
            (Some(fa), Some(fb)) => (fa * fb).sqrt(),
            (Some(f), None) | (None, Some(f)) => f,
            (None, None) => DEFAULT_BODY_FRICTION,
        };
        let restitution = a.restitution.unwrap_or(0.0).max(b.restitution.unwrap_or(0.0));
        ContactMaterial { static_friction: friction, kinetic_friction: friction, restitution }
    }
}

impl ContactMaterial {
    /// Combines a collider's material with a body's: friction by the geometric mean,
    /// restitution by the larger (as Box2D and most engines do); what the body leaves out is the
    /// collider's.
    pub fn combine(self, body: BodyContact) -> ContactMaterial {
        let mix = |mu: f64| body.friction.map_or(mu, |b| (mu * b).sqrt());
        ContactMaterial {
            static_friction: mix(self.static_friction),
            kinetic_friction: mix(self.kinetic_friction),
            restitution: body.restitution.map_or(self.restitution, |e| e.max(self.restitution)),
        }
    }
}

impl crate::checkpoint::Persist for ContactMaterial {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.static_friction)?;
        ar.item(&mut self.kinetic_friction)?;
        ar.item(&mut self.restitution)
    }
}
