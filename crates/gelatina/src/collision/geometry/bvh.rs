//! A bounding-volume hierarchy of axis-aligned boxes: built once from the items' boxes (median
//! split along the longest axis), refit when the items move (the topology is kept, only the
//! boxes grow or shrink), queried against a box or against another hierarchy.

use crate::Vec3;

/// Items per leaf.
const LEAF_ITEMS: usize = 4;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner [m].
    pub lo: Vec3,
    /// Upper corner [m].
    pub hi: Vec3,
}

impl Aabb {
    /// The empty box (the identity of `union`).
    pub const EMPTY: Aabb = Aabb {
        lo: Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        hi: Vec3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
    };

    /// The box around `points`, grown by `margin` on every side.
    pub fn around(points: &[Vec3], margin: f64) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in points {
            b.lo = b.lo.inf(p);
            b.hi = b.hi.sup(p);
        }
        Aabb { lo: b.lo - Vec3::repeat(margin), hi: b.hi + Vec3::repeat(margin) }
    }

    /// The smallest box holding both.
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { lo: self.lo.inf(&o.lo), hi: self.hi.sup(&o.hi) }
    }

    /// Whether the boxes overlap (touching counts). (Written out per axis, without branches:
    /// the broad phase spends most of its time here.)
    #[inline]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        (self.lo.x <= o.hi.x)
            & (o.lo.x <= self.hi.x)
            & (self.lo.y <= o.hi.y)
            & (o.lo.y <= self.hi.y)
            & (self.lo.z <= o.hi.z)
            & (o.lo.z <= self.hi.z)
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    /// Items `order[start..end]`.
    Leaf { start: usize, end: usize },
    /// Children's node indices (both after this node in `nodes`).
    Inner { left: usize, right: usize },
}

#[derive(Debug, Clone, Copy)]
struct Node {
    bounds: Aabb,
    kind: Kind,
}

/// The hierarchy over items 0..len.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<usize>,
}

impl Bvh {
    /// A hierarchy over items with these boxes.
    pub fn new(boxes: &[Aabb]) -> Bvh {
        let mut bvh = Bvh { nodes: Vec::new(), order: (0..boxes.len()).collect() };
        if !boxes.is_empty() {
            bvh.build(boxes, 0, boxes.len());
        }
        bvh
    }

    fn build(&mut self, boxes: &[Aabb], start: usize, end: usize) -> usize {
        let bounds = self.order[start..end].iter().fold(Aabb::EMPTY, |b, &i| b.union(&boxes[i]));
        let index = self.nodes.len();
        self.nodes.push(Node { bounds, kind: Kind::Leaf { start, end } });
        if end - start <= LEAF_ITEMS {
            return index;
        }
        let extent = bounds.hi - bounds.lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let centre = |i: usize| boxes[i].lo[axis] + boxes[i].hi[axis];
        let mid = (end - start) / 2;
        self.order[start..end].select_nth_unstable_by(mid, |&a, &b| centre(a).total_cmp(&centre(b)));
        let left = self.build(boxes, start, start + mid);
        let right = self.build(boxes, start + mid, end);
        self.nodes[index].kind = Kind::Inner { left, right };
        index
    }

    /// The box around every item (as last built or refit); None for no items.
    pub fn bounds(&self) -> Option<Aabb> {
        self.nodes.first().map(|n| n.bounds)
    }

    /// Each item's place in the order [`Bvh::for_each_overlapping`] visits items (a node's
    /// right child before its left, a leaf's items in order): sorting pairs found another way
    /// by it gives the order of per-item queries.
    pub fn visit_rank(&self) -> Vec<usize> {
        let mut rank = vec![0; self.order.len()];
        let mut stack = if self.nodes.is_empty() { Vec::new() } else { vec![0] };
        let mut next = 0;
        while let Some(k) = stack.pop() {
            match self.nodes[k].kind {
                Kind::Leaf { start, end } => {
                    for &i in &self.order[start..end] {
                        rank[i] = next;
                        next += 1;
                    }
                }
                Kind::Inner { left, right } => stack.extend([left, right]),
            }
        }
        rank
    }

    /// Sets the items' boxes (same items as at construction), keeping the topology.
    pub fn refit(&mut self, boxes: &[Aabb]) {
        // Children come after their parent, so a backward sweep sees them first.
        for k in (0..self.nodes.len()).rev() {
            self.nodes[k].bounds = match self.nodes[k].kind {
                Kind::Leaf { start, end } => self.order[start..end].iter().fold(Aabb::EMPTY, |b, &i| b.union(&boxes[i])),
                Kind::Inner { left, right } => self.nodes[left].bounds.union(&self.nodes[right].bounds),
            };
        }
    }

    /// Calls `f(item)` for every item whose box (as last built or refit) overlaps `query`; the
    /// caller tests the item itself.
    pub fn for_each_overlapping(&self, query: &Aabb, boxes: &[Aabb], mut f: impl FnMut(usize)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = [0usize; 64];
        let mut depth = 1;
        while depth > 0 {
            depth -= 1;
            let node = &self.nodes[stack[depth]];
            if !node.bounds.overlaps(query) {
                continue;
            }
            match node.kind {
                Kind::Leaf { start, end } => self.order[start..end].iter().filter(|&&i| boxes[i].overlaps(query)).for_each(|&i| f(i)),
                Kind::Inner { left, right } => {
                    stack[depth] = left;
                    stack[depth + 1] = right;
                    depth += 2;
                }
            }
        }
    }

    /// Calls `f(i, j)` for every item i of `self` and j of `other` whose boxes overlap. With
    /// `other` the same hierarchy (`same = true`), each unordered pair comes once, as (i, j) with i < j, and items
    /// are not paired with themselves. `stack` is scratch (kept by the caller so that repeated
    /// searches do not allocate).
    pub fn for_each_overlapping_pair(
        &self,
        boxes: &[Aabb],
        other: &Bvh,
        other_boxes: &[Aabb],
        same: bool,
        stack: &mut Vec<(usize, usize)>,
        mut f: impl FnMut(usize, usize),
    ) {
        if self.nodes.is_empty() || other.nodes.is_empty() {
            return;
        }
        stack.clear();
        stack.push((0, 0));
        while let Some((a, b)) = stack.pop() {
            // Within one hierarchy, the pair (a, b) and (b, a) are the same: keep a ≤ b.
            if same && a > b {
                continue;
            }
            let (na, nb) = (&self.nodes[a], &other.nodes[b]);
            if !na.bounds.overlaps(&nb.bounds) {
                continue;
            }
            match (na.kind, nb.kind) {
                (Kind::Leaf { start: sa, end: ea }, Kind::Leaf { start: sb, end: eb }) => {
                    // Within one leaf of one hierarchy, each pair once; between two leaves of
                    // one hierarchy, the items differ and come out ordered.
                    let within = same && a == b;
                    for &i in &self.order[sa..ea] {
                        for &j in &other.order[sb..eb] {
                            if (!within || i < j) && boxes[i].overlaps(&other_boxes[j]) {
                                if same {
                                    f(i.min(j), i.max(j));
                                } else {
                                    f(i, j);
                                }
                            }
                        }
                    }
                }
                (Kind::Inner { left, right }, Kind::Leaf { .. }) => stack.extend([(left, b), (right, b)]),
                (Kind::Leaf { .. }, Kind::Inner { left, right }) => stack.extend([(a, left), (a, right)]),
                (Kind::Inner { left: la, right: ra }, Kind::Inner { left: lb, right: rb }) => {
                    if same && a == b {
                        stack.extend([(la, la), (ra, ra), (la.min(ra), la.max(ra))]);
                    } else {
                        stack.extend([(la, lb), (la, rb), (ra, lb), (ra, rb)]);
                    }
                }
            }
        }
    }
}

impl crate::checkpoint::Persist for Aabb {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.lo)?;
        ar.item(&mut self.hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxes(seed: u64, count: usize) -> Vec<Aabb> {
        let mut state = seed;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count)
            .map(|_| {
                let c = Vec3::new(next(), next(), next());
                Aabb::around(&[c], 0.02 + 0.05 * next())
            })
            .collect()
    }

    #[test]
    fn pairs_and_queries_match_brute_force_after_a_refit() {
        let a = boxes(1, 300);
        let mut bvh = Bvh::new(&a);
        // Move every box: the refit hierarchy must still find everything.
        let moved: Vec<Aabb> = a.iter().map(|b| Aabb { lo: b.lo * 0.7, hi: b.hi * 0.7 + Vec3::repeat(0.01) }).collect();
        bvh.refit(&moved);
        let mut found = Vec::new();
        bvh.for_each_overlapping_pair(&moved, &bvh, &moved, true, &mut Vec::new(), |i, j| found.push((i, j)));
        found.sort_unstable();
        let brute: Vec<(usize, usize)> =
            (0..300).flat_map(|i| (i + 1..300).map(move |j| (i, j))).filter(|&(i, j)| moved[i].overlaps(&moved[j])).collect();
        assert_eq!(found, brute);
        let b = boxes(2, 120);
        let other = Bvh::new(&b);
        let mut found = Vec::new();
        bvh.for_each_overlapping_pair(&moved, &other, &b, false, &mut Vec::new(), |i, j| found.push((i, j)));
        found.sort_unstable();
        let brute: Vec<(usize, usize)> =
            (0..300).flat_map(|i| (0..120).map(move |j| (i, j))).filter(|&(i, j)| moved[i].overlaps(&b[j])).collect();
        assert_eq!(found, brute);
        let query = Aabb { lo: Vec3::repeat(0.2), hi: Vec3::repeat(0.4) };
        let mut hits = Vec::new();
        bvh.for_each_overlapping(&query, &moved, |i| hits.push(i));
        // A query visits items in the order of their visit rank.
        let rank = bvh.visit_rank();
        assert!(hits.windows(2).all(|w| rank[w[0]] < rank[w[1]]), "a query's items out of visit order");
        let mut ranks = rank.clone();
        ranks.sort_unstable();
        assert_eq!(ranks, (0..300).collect::<Vec<_>>());
        hits.sort_unstable();
        let brute: Vec<usize> = (0..300).filter(|&i| moved[i].overlaps(&query)).collect();
        assert_eq!(hits, brute);
    }
}
