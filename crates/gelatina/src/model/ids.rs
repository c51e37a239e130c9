//! Typed indices, so that a body, a body-local vertex index and a global one cannot be confused
//! (as rapier's `RigidBodyHandle`).

/// A body of a [`super::ModelBuilder`] (and of the model it builds), as `add_body` returns it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BodyId(pub usize);

/// A global vertex index: the bodies' vertices numbered one body after another, in the order the
/// bodies were added. A body-local index becomes one through
/// [`super::ModelBuilder::global_vertex`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VertexId(pub usize);

impl BodyId {
    /// The body's position in the model's `bodies`.
    pub fn index(self) -> usize {
        self.0
    }
}

impl VertexId {
    /// The index into the model's per-vertex arrays.
    pub fn index(self) -> usize {
        self.0
    }
}

/// The indices of `ids`.
pub fn indices(ids: &[VertexId]) -> Vec<usize> {
    ids.iter().map(|v| v.0).collect()
}
