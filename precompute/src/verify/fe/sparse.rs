//! Sparse storage: a fused CSR for the Newmark right-hand side and faer's sparse Cholesky / LU wrappers.

use super::FeError;
use super::mesh::Triplets;
use faer::Par;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, MatMut, Side};
use num_complex::Complex64;

/// Row-compressed storage of two symmetric matrices on their union pattern (values `[a_ij, b_ij]`).
///
/// One pass computes `A p + B q`: the Newmark right-hand side `M (...) + C (...)`.
#[derive(Debug, Clone)]
pub(crate) struct PairCsr {
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<[f64; 2]>,
}

impl PairCsr {
    pub fn new(n: usize, a: &Triplets, b: &Triplets) -> Self {
        let mut all: Vec<(usize, usize, [f64; 2])> = a
            .iter()
            .map(|&(i, j, v)| (i, j, [v, 0.0]))
            .chain(b.iter().map(|&(i, j, v)| (i, j, [0.0, v])))
            .collect();
        all.sort_unstable_by_key(|&(i, j, _)| (i, j));
        let mut row_ptr = vec![0; n + 1];
        let mut col: Vec<u32> = Vec::new();
        let mut val: Vec<[f64; 2]> = Vec::new();
        let mut last = None;
        for (i, j, v) in all {
            if last == Some((i, j)) {
                let e = val.last_mut().expect("a previous entry");
                e[0] += v[0];
                e[1] += v[1];
            } else {
                col.push(u32::try_from(j).expect("fewer than 2^32 degrees of freedom"));
                val.push(v);
                row_ptr[i + 1] += 1;
                last = Some((i, j));
            }
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        PairCsr { row_ptr, col, val }
    }

    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.val.len()
    }

    /// `out = A p + B q`.
    #[inline]
    pub fn apply(&self, p: &[f64], q: &[f64], out: &mut [f64]) {
        assert!(
            p.len() == out.len() && q.len() == out.len() && self.row_ptr.len() == out.len() + 1
        );
        for (o, w) in out.iter_mut().zip(self.row_ptr.windows(2)) {
            let (cols, vals) = (&self.col[w[0]..w[1]], &self.val[w[0]..w[1]]);
            let mut s = 0.0;
            for (&j, v) in cols.iter().zip(vals) {
                let j = j as usize;
                s += v[0] * p[j] + v[1] * q[j];
            }
            *o = s;
        }
    }
}

/// Sum of scaled triplet lists, upper triangle only, as faer triplets.
fn upper<T: Copy>(
    parts: &[(&Triplets, T)],
    mul: impl Fn(f64, T) -> T,
) -> Vec<Triplet<usize, usize, T>> {
    parts
        .iter()
        .flat_map(|&(t, s)| {
            t.iter()
                .filter(|&&(i, j, _)| i <= j)
                .map(move |&(i, j, v)| (i, j, v, s))
        })
        .map(|(i, j, v, s)| Triplet::new(i, j, mul(v, s)))
        .collect()
}

/// Sparse Cholesky factor `P A P^T = L L^T` of a symmetric positive definite matrix (faer, AMD ordering).
#[derive(Debug)]
pub(crate) struct SpdFactor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    n: usize,
}

impl SpdFactor {
    /// Factorize `sum_k s_k A_k` (each `A_k` a symmetric triplet list).
    pub fn new(n: usize, parts: &[(&Triplets, f64)]) -> Result<Self, FeError> {
        let trip = upper(parts, |v, s| v * s);
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip)
            .map_err(|e| FeError::Factorization(format!("assembly: {e:?}")))?;
        let symbolic = factorize_symbolic_cholesky(
            a.symbolic(),
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| FeError::Factorization(format!("symbolic: {e:?}")))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let mut mem = MemBuffer::new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        );
        symbolic
            .factorize_numeric_llt(
                &mut values,
                a.as_ref(),
                Side::Upper,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| {
                FeError::Factorization(format!("matrix is not positive definite ({e:?})"))
            })?;
        Ok(SpdFactor {
            symbolic,
            values,
            n,
        })
    }

    /// Entries of the factor `L`.
    pub fn factor_nnz(&self) -> usize {
        self.values.len()
    }

    /// Scratch memory for [`Self::solve_in_place`].
    pub fn scratch(&self) -> MemBuffer {
        MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
    }

    /// Overwrite `rhs` with `A^-1 rhs` (no allocation).
    #[inline]
    pub fn solve_in_place(&self, rhs: &mut [f64], scratch: &mut MemBuffer) {
        let rhs = MatMut::from_column_major_slice_mut(rhs, self.n, 1);
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(scratch),
        );
    }
}

/// Solve the complex symmetric system `(sum_k s_k A_k) x = b` by faer's sparse LU.
pub(crate) fn solve_complex(
    n: usize,
    parts: &[(&Triplets, Complex64)],
    rhs: &mut [Complex64],
) -> Result<(), FeError> {
    use faer::linalg::solvers::Solve;
    let full: Vec<Triplet<usize, usize, Complex64>> = parts
        .iter()
        .flat_map(|&(t, s)| t.iter().map(move |&(i, j, v)| Triplet::new(i, j, s * v)))
        .collect();
    let a = SparseColMat::<usize, Complex64>::try_new_from_triplets(n, n, &full)
        .map_err(|e| FeError::Factorization(format!("assembly: {e:?}")))?;
    let symbolic = SymbolicLu::try_new(a.symbolic())
        .map_err(|e| FeError::Factorization(format!("symbolic LU: {e:?}")))?;
    let lu = Lu::try_new_with_symbolic(symbolic, a.as_ref())
        .map_err(|e| FeError::Factorization(format!("LU: {e:?}")))?;
    lu.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
    Ok(())
}
