//! The lowest modes of a sparse generalized symmetric eigenproblem K φ = λ M φ.
//!
//! Shift-invert Lanczos (shift 0): the operator A = K⁻¹ M is symmetric in the M inner
//! product and its largest eigenvalues θ = 1/λ are the structure's lowest, so a few dozen
//! Krylov steps find them. K is factored once (`cholesky`: envelope form after a reverse
//! Cuthill–McKee ordering); every step is one pair of triangular solves and one product
//! with M.
//! The Krylov basis is kept M-orthonormal by full re-orthogonalisation (twice), which costs
//! n · steps² and is what makes plain Lanczos reliable at these sizes (a few thousand
//! DOFs, under a hundred steps). The Ritz vectors are then mass-normalised by construction.
//!
//! A stiffness matrix that is not positive definite (a mechanism, a rigid-body mode, an
//! unsupported DOF) makes the factorisation fail: that is reported, never papered over.

use super::cholesky::EnvelopeCholesky;
pub use super::sparse::{OutOfRange, SymmetricSparse};
use nalgebra::{DMatrix, SymmetricEigen};

/// Settings of the Lanczos iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LanczosParams {
    /// A Ritz pair is accepted when its residual ‖A x − θ x‖_M ≤ tolerance · θ.
    pub tolerance: f64,
    /// The Krylov space grows to at most this many vectors (capped by n).
    pub max_steps: usize,
    /// Seed of the deterministic start vector.
    pub seed: u64,
}

impl Default for LanczosParams {
    fn default() -> LanczosParams {
        LanczosParams {
            tolerance: 1e-11,
            max_steps: 400,
            seed: 0x5eed_1a7c,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EigenError {
    #[error(
        "the stiffness matrix is not positive definite (factorisation failed at pivot {pivot}): the model has a mechanism or an unrestrained rigid-body motion; add supports or springs"
    )]
    NotPositiveDefinite { pivot: usize },
    #[error("{requested} modes requested but the model has only {available} degrees of freedom")]
    TooManyModes { requested: usize, available: usize },
    #[error(
        "the Lanczos iteration found only {converged} of {requested} modes to tolerance within {steps} steps"
    )]
    NotConverged {
        converged: usize,
        requested: usize,
        steps: usize,
    },
    #[error("the sparse matrix could not be built: {0}")]
    Assembly(#[from] OutOfRange),
}

/// Eigenvalues λ (ascending) and M-normalised eigenvectors.
#[derive(Debug, Clone)]
pub struct Eigenpairs {
    pub values: Vec<f64>,
    pub vectors: Vec<Vec<f64>>,
    /// Krylov steps taken.
    pub steps: usize,
}

fn m_dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// SplitMix64: a deterministic start vector (no RNG crate for one vector).
fn start_vector(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

/// The `count` lowest eigenpairs of K φ = λ M φ (K, M symmetric, K positive definite).
pub fn lowest_modes(
    k: &SymmetricSparse,
    m: &SymmetricSparse,
    count: usize,
    params: &LanczosParams,
) -> Result<Eigenpairs, EigenError> {
    let n = k.n;
    if count > n {
        return Err(EigenError::TooManyModes {
            requested: count,
            available: n,
        });
    }
    let llt = EnvelopeCholesky::factor(k)
        .map_err(|e| EigenError::NotPositiveDefinite { pivot: e.index })?;
    let mut work = vec![0.0; n];
    let mut solve = |x: &mut Vec<f64>| llt.solve_in_place(x, &mut work);

    // Enough room for slow convergence of close pairs, but not n vectors of a big model.
    let max_steps = params.max_steps.min(4 * count + 80).min(n).max(count);
    // Krylov basis V (M-orthonormal) and M V, column by column.
    let mut v: Vec<Vec<f64>> = Vec::with_capacity(max_steps);
    let mut mv: Vec<Vec<f64>> = Vec::with_capacity(max_steps);
    let (mut alpha, mut beta) = (Vec::<f64>::new(), Vec::<f64>::new());

    // Start in the range of A (purges components the operator cannot see).
    let mut q = start_vector(n, params.seed);
    let mut mq = vec![0.0; n];
    m.mul(&q, &mut mq);
    solve(&mut mq);
    q = mq;
    let mut mq = vec![0.0; n];
    m.mul(&q, &mut mq);
    let norm = m_dot(&q, &mq).sqrt();
    q.iter_mut().for_each(|x| *x /= norm);
    mq.iter_mut().for_each(|x| *x /= norm);

    let first_check = (2 * count + 20).min(max_steps);
    let mut w = vec![0.0; n];
    let mut mw = vec![0.0; n];
    loop {
        let j = v.len();
        w.copy_from_slice(&mq);
        solve(&mut w);
        let a = m_dot(&mq, &w);
        v.push(q.clone());
        mv.push(mq.clone());
        alpha.push(a);
        // Full re-orthogonalisation against every basis vector, twice.
        for _ in 0..2 {
            for (vi, mvi) in v.iter().zip(&mv) {
                let c = m_dot(mvi, &w);
                w.iter_mut().zip(vi).for_each(|(x, y)| *x -= c * y);
            }
        }
        m.mul(&w, &mut mw);
        let b = m_dot(&w, &mw).max(0.0).sqrt();
        let steps = j + 1;
        let exhausted = b <= 1e-14 * a.abs() || steps >= max_steps;
        // Ritz values every 10 steps once the space can hold the modes, and at the end.
        let check = exhausted || (steps >= first_check && steps.is_multiple_of(10));
        if check
            && let Some(pairs) = ritz(&v, &alpha, &beta, b, count, params.tolerance, exhausted)?
        {
            return Ok(pairs);
        }
        beta.push(b);
        q.iter_mut().zip(&w).for_each(|(x, y)| *x = y / b);
        mq.iter_mut().zip(&mw).for_each(|(x, y)| *x = y / b);
    }
}

/// Ritz pairs of the tridiagonal T; Some when the `count` largest θ have converged.
fn ritz(
    v: &[Vec<f64>],
    alpha: &[f64],
    beta: &[f64],
    next_beta: f64,
    count: usize,
    tolerance: f64,
    last: bool,
) -> Result<Option<Eigenpairs>, EigenError> {
    let m = alpha.len();
    let mut t = DMatrix::zeros(m, m);
    for i in 0..m {
        t[(i, i)] = alpha[i];
        if i + 1 < m {
            t[(i, i + 1)] = beta[i];
            t[(i + 1, i)] = beta[i];
        }
    }
    let eig = SymmetricEigen::new(t);
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let take = count.min(m);
    let converged = order[..take]
        .iter()
        .take_while(|&&i| {
            let theta = eig.eigenvalues[i];
            theta > 0.0 && (next_beta * eig.eigenvectors[(m - 1, i)]).abs() <= tolerance * theta
        })
        .count();
    if converged < count {
        return if last {
            Err(EigenError::NotConverged {
                converged,
                requested: count,
                steps: m,
            })
        } else {
            Ok(None)
        };
    }
    let n = v[0].len();
    let mut values = Vec::with_capacity(count);
    let mut vectors = Vec::with_capacity(count);
    for &i in &order[..count] {
        values.push(1.0 / eig.eigenvalues[i]);
        let mut x = vec![0.0; n];
        for (j, vj) in v.iter().enumerate() {
            let s = eig.eigenvectors[(j, i)];
            x.iter_mut().zip(vj).for_each(|(a, b)| *a += s * b);
        }
        vectors.push(x);
    }
    Ok(Some(Eigenpairs {
        values,
        vectors,
        steps: m,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed–fixed chain of springs and masses: λ_j = (2k/m)(1 − cos(jπ/(n+1))).
    fn chain(n: usize) -> (SymmetricSparse, SymmetricSparse) {
        let (kk, mm) = (3.0, 2.0);
        let mut ke = Vec::new();
        let mut me = Vec::new();
        for i in 0..n {
            ke.push((i, i, 2.0 * kk));
            me.push((i, i, mm));
            if i + 1 < n {
                ke.push((i, i + 1, -kk));
                ke.push((i + 1, i, -kk));
            }
        }
        (
            SymmetricSparse::from_entries(n, &ke).unwrap(),
            SymmetricSparse::from_entries(n, &me).unwrap(),
        )
    }

    #[test]
    fn chain_of_springs_matches_the_closed_form() {
        let n = 500;
        let (k, m) = chain(n);
        let pairs = lowest_modes(&k, &m, 6, &LanczosParams::default()).unwrap();
        for (j, lam) in pairs.values.iter().enumerate() {
            let exact =
                3.0 * (1.0 - ((j + 1) as f64 * std::f64::consts::PI / (n + 1) as f64).cos());
            assert!(
                (lam - exact).abs() < 1e-9 * exact,
                "mode {j}: {lam} vs {exact}"
            );
        }
        // Mass-normalised: φᵀ M φ = 1, and M-orthogonal.
        let mut mx = vec![0.0; n];
        m.mul(&pairs.vectors[0], &mut mx);
        assert!((m_dot(&pairs.vectors[0], &mx) - 1.0).abs() < 1e-10);
        assert!(m_dot(&pairs.vectors[1], &mx).abs() < 1e-10);
    }

    #[test]
    fn a_free_chain_is_refused() {
        // No ends fixed: a rigid-body mode, K singular.
        let n = 20;
        let mut ke = Vec::new();
        for i in 0..n - 1 {
            ke.extend([
                (i, i, 1.0),
                (i + 1, i + 1, 1.0),
                (i, i + 1, -1.0),
                (i + 1, i, -1.0),
            ]);
        }
        let k = SymmetricSparse::from_entries(n, &ke).unwrap();
        let m = SymmetricSparse::from_entries(n, &(0..n).map(|i| (i, i, 1.0)).collect::<Vec<_>>())
            .unwrap();
        let e = lowest_modes(&k, &m, 3, &LanczosParams::default()).unwrap_err();
        assert!(matches!(e, EigenError::NotPositiveDefinite { .. }), "{e}");
    }
}
