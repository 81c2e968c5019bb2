//! The Cholesky factor K = P L Lᵀ Pᵀ of a sparse symmetric positive definite matrix, in
//! envelope (profile) form after a reverse Cuthill–McKee ordering P.
//!
//! A finite-element mesh's stiffness couples each node with its neighbours only; numbered
//! breadth-first from a node at one end of the mesh (Cuthill–McKee, reversed: George's
//! variant, which never has a larger envelope), every row's nonzeros sit within a short
//! distance of its diagonal. The factor fills in only inside that envelope (row i from
//! its first nonzero column), so it is stored row by row from there: for a plate strip of
//! a few thousand DOFs, a few hundred thousand reals and a few tens of millions of
//! operations, once per model. Each solve is one forward and one backward sweep.

use super::sparse::SymmetricSparse;

/// L in envelope form, rows in the permuted order, and the permutation.
#[derive(Debug, Clone)]
pub struct EnvelopeCholesky {
    /// `order[i]`: the original index of permuted row i.
    order: Vec<usize>,
    /// Row i's first column (in the permuted numbering).
    first: Vec<usize>,
    /// Row i's entries first[i] ..= i at start[i] ..
    start: Vec<usize>,
    values: Vec<f64>,
}

/// The factorisation met a pivot that is not positive: at this row (original numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NonPositivePivot {
    pub index: usize,
}

impl EnvelopeCholesky {
    /// Factors `a` (both triangles stored).
    pub fn factor(a: &SymmetricSparse) -> Result<EnvelopeCholesky, NonPositivePivot> {
        let n = a.n;
        let order = reverse_cuthill_mckee(a);
        let mut position = vec![0; n];
        for (i, &o) in order.iter().enumerate() {
            position[o] = i;
        }
        // The envelope: each permuted row's first nonzero column.
        let mut first: Vec<usize> = (0..n).collect();
        for (i, &o) in order.iter().enumerate() {
            for (r, _) in a.column(o) {
                first[i] = first[i].min(position[r]);
            }
        }
        let mut start = Vec::with_capacity(n + 1);
        let mut total = 0;
        for (i, &f) in first.iter().enumerate() {
            start.push(total);
            total += i - f + 1;
        }
        start.push(total);
        let mut values = vec![0.0; total];
        for (i, &o) in order.iter().enumerate() {
            for (r, v) in a.column(o) {
                let j = position[r];
                if j <= i {
                    values[start[i] + j - first[i]] += v;
                }
            }
        }
        // Row by row: l_ij = (a_ij − Σ_k l_ik l_jk) / l_jj over k from the later first
        // column, then l_ii = √(a_ii − Σ_k l_ik²).
        for i in 0..n {
            let (fi, si) = (first[i], start[i]);
            for j in fi..i {
                let (fj, sj) = (first[j], start[j]);
                let k0 = fi.max(fj);
                let mut s = values[si + j - fi];
                for k in k0..j {
                    s -= values[si + k - fi] * values[sj + k - fj];
                }
                values[si + j - fi] = s / values[sj + j - fj];
            }
            let mut d = values[si + i - fi];
            for k in fi..i {
                d -= values[si + k - fi] * values[si + k - fi];
            }
            // A NaN pivot (from a NaN entry) is refused as well.
            if d.is_nan() || d <= 0.0 {
                return Err(NonPositivePivot { index: order[i] });
            }
            values[si + i - fi] = d.sqrt();
        }
        Ok(EnvelopeCholesky {
            order,
            first,
            start,
            values,
        })
    }

    /// x ← K⁻¹ x, with `work` (n reals) as scratch.
    pub fn solve_in_place(&self, x: &mut [f64], work: &mut [f64]) {
        let n = self.order.len();
        for (w, &o) in work.iter_mut().zip(&self.order) {
            *w = x[o];
        }
        // L y = b, row by row.
        for i in 0..n {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &self.values[si..si + i - fi + 1];
            let mut s = work[i];
            for (l, y) in row[..i - fi].iter().zip(&work[fi..i]) {
                s -= l * y;
            }
            work[i] = s / row[i - fi];
        }
        // Lᵀ x = y, column by column (row i of L is column i of Lᵀ).
        for i in (0..n).rev() {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &self.values[si..si + i - fi + 1];
            let xi = work[i] / row[i - fi];
            work[i] = xi;
            for (l, y) in row[..i - fi].iter().zip(&mut work[fi..i]) {
                *y -= l * xi;
            }
        }
        for (w, &o) in work.iter().zip(&self.order) {
            x[o] = *w;
        }
    }

    /// Reals the factor holds (its envelope).
    pub fn stored(&self) -> usize {
        self.values.len()
    }
}

/// The reverse Cuthill–McKee order of `a`'s graph: each connected part breadth-first from
/// a pseudo-peripheral node (the far end of a breadth-first search, repeated while the
/// search gets deeper), neighbours by ascending degree; then reversed.
fn reverse_cuthill_mckee(a: &SymmetricSparse) -> Vec<usize> {
    let n = a.n;
    let neighbours = |i: usize| a.column(i).map(|(r, _)| r).filter(move |&r| r != i);
    let degree: Vec<usize> = (0..n).map(|i| neighbours(i).count()).collect();
    let mut placed = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut level = vec![usize::MAX; n];
    // Breadth-first levels from `root` within its part; returns (depth, a deepest node of
    // least degree).
    let levels_from = |root: usize, level: &mut [usize]| -> (usize, usize) {
        let mut queue = vec![root];
        level[root] = 0;
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            for r in neighbours(i) {
                if level[r] == usize::MAX {
                    level[r] = level[i] + 1;
                    queue.push(r);
                }
            }
        }
        let depth = queue.iter().map(|&i| level[i]).max().unwrap_or(0);
        let far = queue
            .iter()
            .copied()
            .filter(|&i| level[i] == depth)
            .min_by_key(|&i| (degree[i], i))
            .unwrap_or(root);
        for &i in &queue {
            level[i] = usize::MAX;
        }
        (depth, far)
    };
    for seed in 0..n {
        if placed[seed] {
            continue;
        }
        // A pseudo-peripheral root of this part.
        let mut root = seed;
        let (mut depth, mut far) = levels_from(root, &mut level);
        for _ in 0..8 {
            let (d, f) = levels_from(far, &mut level);
            if d <= depth {
                break;
            }
            (root, depth, far) = (far, d, f);
        }
        let begin = order.len();
        order.push(root);
        placed[root] = true;
        let mut head = begin;
        let mut next: Vec<usize> = Vec::new();
        while head < order.len() {
            let i = order[head];
            head += 1;
            // A column holds each row once (duplicates are summed on assembly).
            next.clear();
            next.extend(neighbours(i).filter(|&r| !placed[r]));
            next.sort_by_key(|&r| (degree[r], r));
            for &r in &next {
                placed[r] = true;
                order.push(r);
            }
        }
    }
    order.reverse();
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shifted 5-point Laplacian on an nx × ny grid (SPD), its nodes numbered in a
    /// scrambled order so that the ordering has work to do; returns the matrix and n.
    fn grid(nx: usize, ny: usize) -> SymmetricSparse {
        let n = nx * ny;
        // A fixed scramble: i ↦ (i · 7919) mod n (7919 prime, coprime to these n).
        let id = |x: usize, y: usize| (x * ny + y) * 7919 % n;
        let mut e = Vec::new();
        for x in 0..nx {
            for y in 0..ny {
                let i = id(x, y);
                e.push((i, i, 4.1 + 0.01 * (i % 5) as f64));
                for (dx, dy) in [(1, 0), (0, 1)] {
                    if x + dx < nx && y + dy < ny {
                        let j = id(x + dx, y + dy);
                        e.extend([(i, j, -1.0), (j, i, -1.0)]);
                    }
                }
            }
        }
        SymmetricSparse::from_entries(n, &e).unwrap()
    }

    #[test]
    fn solves_against_a_dense_cholesky_in_a_narrow_envelope() {
        let (nx, ny) = (60, 9);
        let k = grid(nx, ny);
        let n = k.n;
        let f = EnvelopeCholesky::factor(&k).unwrap();
        // Breadth-first across the short side: each row within about 2 ny of its diagonal.
        assert!(f.stored() <= n * (2 * ny + 2), "{} reals", f.stored());
        let b: Vec<f64> = (0..n)
            .map(|i| ((i * 37 % 101) as f64 - 50.0) / 17.0)
            .collect();
        let mut x = b.clone();
        let mut work = vec![0.0; n];
        f.solve_in_place(&mut x, &mut work);
        // The residual, and nalgebra's dense factor of the same matrix.
        let mut kx = vec![0.0; n];
        k.mul(&x, &mut kx);
        let bn = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        let r = kx
            .iter()
            .zip(&b)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(r < 1e-13 * bn, "residual {r:e}");
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            for (i, v) in k.column(j) {
                dense[(i, j)] = v;
            }
        }
        let want = dense
            .cholesky()
            .unwrap()
            .solve(&nalgebra::DVector::from_vec(b));
        let e = (0..n).map(|i| (x[i] - want[i]).abs()).fold(0.0, f64::max);
        assert!(e < 1e-12, "{e:e}");
    }

    #[test]
    fn an_indefinite_matrix_names_its_pivot() {
        // [[1, 2], [2, 1]]: eigenvalues 3 and −1; and a second, separate part that is fine.
        let e = [
            (0, 0, 1.0),
            (0, 1, 2.0),
            (1, 0, 2.0),
            (1, 1, 1.0),
            (2, 2, 5.0),
        ];
        let k = SymmetricSparse::from_entries(3, &e).unwrap();
        let err = EnvelopeCholesky::factor(&k).unwrap_err();
        assert!(err.index < 2, "{err:?}");
    }
}
