//! Errors of the engine. Every message names the offending item (tet, vertex, body, parameter)
//! and says what would be valid, so the Python layer can show it to a user as it is.

use thiserror::Error;

/// A problem with a tetrahedral mesh, naming the tet or vertex at fault.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshError {
    /// The mesh has no tetrahedra.
    #[error("the mesh has no tetrahedra; a body needs at least one tet")]
    Empty,
    /// A tet refers to a vertex index that does not exist.
    #[error("tet {tet} refers to vertex {index}, but the mesh has {vertex_count} vertices (valid indices are 0..{vertex_count})")]
    VertexIndexOutOfRange {
        /// Offending tet.
        tet: usize,
        /// The out-of-range index.
        index: usize,
        /// Number of vertices in the mesh.
        vertex_count: usize,
    },
    /// A tet names the same vertex twice.
    #[error("tet {tet} uses vertex {vertex} more than once; a tet needs four distinct vertices")]
    RepeatedVertex {
        /// Offending tet.
        tet: usize,
        /// The repeated vertex.
        vertex: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {value}; coordinates must be finite numbers")]
    NonFiniteCoordinate {
        /// Offending vertex.
        vertex: usize,
        /// The coordinate value.
        value: f64,
    },
    /// A tet has (nearly) zero volume.
    #[error(
        "tet {tet} is degenerate: its volume {volume:e} is below {tolerance:e} (relative tolerance {relative:e} of its longest edge cubed)"
    )]
    DegenerateTet {
        /// Offending tet.
        tet: usize,
        /// Its signed volume.
        volume: f64,
        /// The absolute volume under which it counts as degenerate.
        tolerance: f64,
        /// The relative tolerance used.
        relative: f64,
    },
    /// A vertex belongs to no tet.
    #[error("vertex {vertex} belongs to no tet; remove unreferenced vertices (gelatina.mesh.TetMesh(..., drop_unreferenced=True) does)")]
    UnreferencedVertex {
        /// Offending vertex.
        vertex: usize,
    },
    /// A mesh-building parameter is out of range.
    #[error("invalid mesh parameter `{name}` = {value}: {allowed}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Given value, as text.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// Any error of the engine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GelatinaError {
    /// A mesh problem, within the named body when there is one.
    #[error("{}{source}", body.as_ref().map(|b| format!("body '{b}': ")).unwrap_or_default())]
    Mesh {
        /// Body the mesh belongs to, when known.
        body: Option<String>,
        /// The mesh problem.
        source: MeshError,
    },
    /// A material parameter is invalid.
    #[error("invalid material parameter `{name}` = {value}: {allowed}")]
    Material {
        /// Parameter name.
        name: &'static str,
        /// Given value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The material model name is unknown.
    #[error("unknown material model '{0}'; valid models are 'liesenfeld-stolfi' and 'stable-neo-hookean'")]
    UnknownMaterial(String),
    /// An invalid model-building request (bad body or vertex reference, bad parameter).
    #[error("{0}")]
    Model(String),
    /// An invalid argument to a simulation call.
    #[error("{0}")]
    InvalidArgument(String),
    /// The mass matrix could not be factorized.
    #[error("the mass matrix could not be factorized: {0}")]
    Factorization(String),
    /// The integrator could not continue.
    #[error("the integration stopped at t = {time} s: {reason}")]
    IntegrationFailed {
        /// Simulated time reached.
        time: f64,
        /// Why it stopped.
        reason: String,
    },
    /// A checkpoint could not be loaded (damaged, or of another layout or simulator).
    #[error("{0}")]
    Checkpoint(String),
}

impl From<MeshError> for GelatinaError {
    fn from(source: MeshError) -> Self {
        GelatinaError::Mesh { body: None, source }
    }
}

/// Result of the engine's fallible calls.
pub type Result<T> = std::result::Result<T, GelatinaError>;
