//! Disjoint sets over `0..n` (union–find with path halving): the one used for graph
//! components, mask components and the reference planner's free cells.
//!
//! The smaller root always absorbs the larger, so a set's root is its smallest element:
//! labels assigned in element order are deterministic, whatever order the unions came in.
//!
//! ```
//! use vrm_core::union_find::UnionFind;
//!
//! let mut sets = UnionFind::new(5);
//! assert_eq!(sets.union(3, 1), Some((1, 3)));
//! assert_eq!(sets.union(4, 3), Some((1, 4)));
//! assert_eq!(sets.union(1, 4), None, "already one set");
//! assert_eq!((sets.find(4), sets.find(0), sets.find(2)), (1, 0, 2));
//! ```

/// Disjoint sets over `0..n` (see the [module docs](self)).
#[derive(Clone, Debug, Default)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons. `n` is at most `u32::MAX + 1` (elements are stored as `u32`).
    #[must_use]
    pub fn new(n: usize) -> Self {
        let mut sets = Self::default();
        sets.reset(n);
        sets
    }

    /// Back to `n` singletons, keeping the allocation.
    pub fn reset(&mut self, n: usize) {
        debug_assert!(n == 0 || u32::try_from(n - 1).is_ok(), "{n} elements do not fit u32");
        self.parent.clear();
        self.parent.extend((0..n).map(|i| i as u32));
    }

    /// The number of elements.
    #[must_use]
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// True without elements.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// The root of `x`'s set: its smallest element.
    pub fn find(&mut self, x: usize) -> usize {
        let mut x = x as u32;
        while self.parent[x as usize] != x {
            let grandparent = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grandparent;
            x = grandparent;
        }
        x as usize
    }

    /// Joins the sets of `a` and `b`: `Some((root, absorbed))`, the two former roots (the
    /// smaller is the joined set's root), when they were apart; `None` when they were one.
    pub fn union(&mut self, a: usize, b: usize) -> Option<(usize, usize)> {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return None;
        }
        let (root, absorbed) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.parent[absorbed] = root as u32;
        Some((root, absorbed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_are_the_smallest_elements_whatever_the_order_of_unions() {
        // A chain joined from its far end, and two pairs.
        let mut sets = UnionFind::new(10);
        for i in (1..6).rev() {
            sets.union(i, i - 1);
        }
        sets.union(9, 7);
        sets.union(8, 9);
        let roots: Vec<usize> = (0..10).map(|i| sets.find(i)).collect();
        assert_eq!(roots, [0, 0, 0, 0, 0, 0, 6, 7, 7, 7]);
        sets.reset(3);
        assert_eq!(sets.len(), 3);
        assert_eq!((0..3).map(|i| sets.find(i)).collect::<Vec<_>>(), [0, 1, 2]);
    }
}
