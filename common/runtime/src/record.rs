//! The per-cycle record, allocated and touched before the first cycle.

/// A fixed number of rows written in place; rows past the end are counted,
/// not stored (the cycle never grows a vector).
#[derive(Debug)]
pub struct Record<T> {
    rows: Vec<T>,
    len: usize,
    /// Rows that did not fit.
    pub dropped: u64,
}

impl<T: Copy + Default> Record<T> {
    /// Room for `capacity` rows, every page touched now.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            rows: vec![T::default(); capacity],
            len: 0,
            dropped: 0,
        }
    }

    #[inline(always)]
    pub fn push(&mut self, row: T) {
        match self.rows.get_mut(self.len) {
            Some(slot) => {
                *slot = row;
                self.len += 1;
            }
            None => self.dropped += 1,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The rows written so far.
    pub fn rows(&self) -> &[T] {
        &self.rows[..self.len]
    }

    /// The rows written, in order.
    pub fn into_rows(mut self) -> Vec<T> {
        self.rows.truncate(self.len);
        self.rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_past_the_capacity_are_counted_not_stored() {
        let mut r = Record::with_capacity(2);
        for v in [1u64, 2, 3, 4] {
            r.push(v);
        }
        assert_eq!((r.len(), r.dropped), (2, 2));
        assert_eq!(r.into_rows(), vec![1, 2]);
    }
}
