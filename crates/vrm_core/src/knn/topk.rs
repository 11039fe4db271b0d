//! Bounded top-k lists for many rows at once: flat arrays, no allocation after creation.
//!
//! Order: ascending `(key, id)` — exact ties are broken by the smaller index. Empty slots
//! hold `(f32::INFINITY, u32::MAX)` and stay at the end of a row.

/// Id of an empty slot.
pub(crate) const EMPTY: u32 = u32::MAX;

/// `rows × k` sorted lists.
#[derive(Clone, Debug)]
pub(crate) struct TopK {
    pub(crate) k: usize,
    pub(crate) keys: Vec<f32>,
    pub(crate) ids: Vec<u32>,
}

#[inline]
pub(crate) fn less(ka: f32, ia: u32, kb: f32, ib: u32) -> bool {
    ka < kb || (ka == kb && ia < ib)
}

impl TopK {
    pub(crate) fn new(rows: usize, k: usize) -> Self {
        Self { k, keys: vec![f32::INFINITY; rows * k], ids: vec![EMPTY; rows * k] }
    }

    pub(crate) fn rows(&self) -> usize {
        self.keys.len().checked_div(self.k).unwrap_or(0)
    }

    /// Appends empty rows up to `rows`.
    pub(crate) fn grow(&mut self, rows: usize) {
        self.keys.resize(rows * self.k, f32::INFINITY);
        self.ids.resize(rows * self.k, EMPTY);
    }

    /// Offers `(key, id)` to `row`; kept when it beats the row's current k-th entry.
    /// The caller guarantees `id` is not already in the row (or accepts a duplicate).
    #[inline]
    pub(crate) fn push(&mut self, row: usize, key: f32, id: u32) {
        let k = self.k;
        let base = row * k;
        let keys = &mut self.keys[base..base + k];
        let ids = &mut self.ids[base..base + k];
        let last = k - 1;
        if !less(key, id, keys[last], ids[last]) {
            return;
        }
        let mut p = last;
        while p > 0 && less(key, id, keys[p - 1], ids[p - 1]) {
            keys[p] = keys[p - 1];
            ids[p] = ids[p - 1];
            p -= 1;
        }
        keys[p] = key;
        ids[p] = id;
    }

    #[cfg(test)]
    /// Like [`push`](Self::push) but ignores an `id` already in the row; returns whether
    /// the row changed.
    #[inline]
    pub(crate) fn push_unique(&mut self, row: usize, key: f32, id: u32) -> bool {
        let k = self.k;
        let base = row * k;
        if !less(key, id, self.keys[base + k - 1], self.ids[base + k - 1]) {
            return false;
        }
        if self.ids[base..base + k].contains(&id) {
            return false;
        }
        self.push(row, key, id);
        true
    }

    /// The row's current worst kept key (infinite while the row is not full).
    #[inline]
    pub(crate) fn worst(&self, row: usize) -> f32 {
        self.keys[row * self.k + self.k - 1]
    }

    /// Row `row` as `(keys, ids)`.
    pub(crate) fn row(&self, row: usize) -> (&[f32], &[u32]) {
        let b = row * self.k;
        (&self.keys[b..b + self.k], &self.ids[b..b + self.k])
    }

    /// Merges `other` (same `k`, at most as many rows) into `self`, row by row.
    /// The two must not share an id within a row.
    pub(crate) fn merge(&mut self, other: &Self) {
        let k = self.k;
        let mut tmp_k = vec![0.0f32; k];
        let mut tmp_i = vec![0u32; k];
        for row in 0..other.rows().min(self.rows()) {
            let (ok, oi) = other.row(row);
            if oi[0] == EMPTY {
                continue;
            }
            let b = row * k;
            let (sk, si) = (&self.keys[b..b + k], &self.ids[b..b + k]);
            let (mut x, mut y) = (0, 0);
            for t in 0..k {
                if y >= k || (x < k && less(sk[x], si[x], ok[y], oi[y])) {
                    tmp_k[t] = sk[x];
                    tmp_i[t] = si[x];
                    x += 1;
                } else {
                    tmp_k[t] = ok[y];
                    tmp_i[t] = oi[y];
                    y += 1;
                }
            }
            self.keys[b..b + k].copy_from_slice(&tmp_k);
            self.ids[b..b + k].copy_from_slice(&tmp_i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_k_smallest_with_ties_by_index() {
        let mut t = TopK::new(1, 3);
        for (key, id) in [(5.0, 0), (1.0, 9), (1.0, 2), (7.0, 3), (1.0, 5), (0.5, 8)] {
            t.push(0, key, id);
        }
        assert_eq!(t.row(0).1, &[8, 2, 5]);
        assert_eq!(t.row(0).0, &[0.5, 1.0, 1.0]);
        assert!(!t.push_unique(0, 0.1, 8));
    }

    #[test]
    fn merge_equals_pushing_everything() {
        let items: Vec<(f32, u32)> = (0..40).map(|i| (((i * 17) % 7) as f32, i)).collect();
        let mut all = TopK::new(1, 5);
        let mut a = TopK::new(1, 5);
        let mut b = TopK::new(1, 5);
        for &(key, id) in &items {
            all.push(0, key, id);
            if id % 3 == 0 {
                a.push(0, key, id);
            } else {
                b.push(0, key, id);
            }
        }
        a.merge(&b);
        assert_eq!(a.row(0), all.row(0));
    }
}
