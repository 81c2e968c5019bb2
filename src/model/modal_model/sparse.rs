//! A symmetric sparse matrix as the finite-element models assemble it and the eigen-solver
//! reads it: both triangles, in compressed columns.

/// An assembled entry outside the matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("entry ({row}, {col}) outside a {n} × {n} matrix")]
pub struct OutOfRange {
    pub row: usize,
    pub col: usize,
    pub n: usize,
}

/// A symmetric sparse matrix, both triangles stored (duplicates are summed on assembly), in
/// compressed columns: column j's rows (ascending) and values at col_ptr[j] .. col_ptr[j+1].
#[derive(Debug, Clone)]
pub struct SymmetricSparse {
    pub n: usize,
    col_ptr: Vec<usize>,
    row: Vec<usize>,
    value: Vec<f64>,
}

impl SymmetricSparse {
    /// From (row, column, value) entries of both triangles; repeated entries are summed.
    pub fn from_entries(n: usize, entries: &[(usize, usize, f64)]) -> Result<Self, OutOfRange> {
        if let Some(&(row, col, _)) = entries.iter().find(|&&(r, c, _)| r >= n || c >= n) {
            return Err(OutOfRange { row, col, n });
        }
        let mut sorted: Vec<(usize, usize, f64)> =
            entries.iter().map(|&(r, c, v)| (c, r, v)).collect();
        sorted.sort_by_key(|&(c, r, _)| (c, r));
        let mut col_ptr = vec![0; n + 1];
        let (mut row, mut value) = (Vec::new(), Vec::<f64>::new());
        let mut last = None;
        for (c, r, v) in sorted {
            if last == Some((c, r)) {
                *value.last_mut().expect("an entry was pushed") += v;
                continue;
            }
            last = Some((c, r));
            col_ptr[c + 1] += 1;
            row.push(r);
            value.push(v);
        }
        for j in 0..n {
            col_ptr[j + 1] += col_ptr[j];
        }
        Ok(SymmetricSparse {
            n,
            col_ptr,
            row,
            value,
        })
    }

    /// Column j's (row, value) pairs, rows ascending.
    pub fn column(&self, j: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let range = self.col_ptr[j]..self.col_ptr[j + 1];
        self.row[range.clone()]
            .iter()
            .copied()
            .zip(self.value[range].iter().copied())
    }

    /// y = A x.
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for (j, &xj) in x.iter().enumerate() {
            for (r, v) in self.column(j) {
                y[r] += v * xj;
            }
        }
    }

    /// The diagonal entry (i, i).
    pub fn diagonal(&self, i: usize) -> f64 {
        self.column(i)
            .find(|&(r, _)| r == i)
            .map_or(0.0, |(_, v)| v)
    }
}
