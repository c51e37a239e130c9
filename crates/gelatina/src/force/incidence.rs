//! Vertex → tet-corner incidence, used to gather per-tet corner forces into vertex forces
//! without write conflicts between threads.

/// For each vertex, the list of `4 * tet + corner` slots that refer to it (CSR layout).
#[derive(Debug, Clone)]
pub struct VertexIncidence {
    /// Start of each vertex's list in `corner`, length vertex_count + 1.
    pub start: Vec<u32>,
    /// Corner slots `4 * tet + corner`, grouped by vertex.
    pub corner: Vec<u32>,
}

impl VertexIncidence {
    /// Builds the incidence of `tet_vertices` over `vertex_count` vertices.
    pub fn new(vertex_count: usize, tet_vertices: &[[u32; 4]]) -> Self {
        let mut start = vec![0u32; vertex_count + 1];
        for t in tet_vertices {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for i in 0..vertex_count {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut corner = vec![0u32; 4 * tet_vertices.len()];
        for (tet, t) in tet_vertices.iter().enumerate() {
            for (c, &v) in t.iter().enumerate() {
                corner[fill[v as usize] as usize] = (4 * tet + c) as u32;
                fill[v as usize] += 1;
            }
        }
        VertexIncidence { start, corner }
    }
}
