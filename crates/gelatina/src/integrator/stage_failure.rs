//! Why a stage of a step cannot be used: the step is then retried smaller (or the run stops).

/// Why a stage of an integrator step cannot be used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StageFailure {
    /// A tet reached zero or negative volume (the barrier was jumped over).
    Inverted {
        /// The tet.
        tet: usize,
    },
    /// A force or acceleration is NaN or infinite (at the first such vertex, where known).
    NonFinite {
        /// The vertex.
        vertex: Option<usize>,
    },
    /// A user force callback failed (it keeps the details).
    Callback,
    /// The hard constraints became singular (for instance a distance constraint of length zero).
    SingularConstraints,
    /// A vertex reached a collider's surface (an implicit step's barrier was jumped over).
    Penetrated {
        /// The vertex.
        vertex: usize,
    },
    /// Newton's iteration of an implicit stage did not converge.
    NotConverged {
        /// Iterations tried.
        iterations: u32,
    },
    /// Newton's linear system could not be solved (not positive definite, or PCG stalled).
    LinearSolve,
}
