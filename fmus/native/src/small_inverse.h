/* The inverse of a small dense matrix (n <= SMALL_INVERSE_MAX) as numpy.linalg.inv computes
 * it with the OpenBLAS numpy ships (LAPACK dgesv on the identity, OpenBLAS's own getf2 and
 * trsm for x86-64): left-looking LU with partial pivoting (the first largest |pivot|, the
 * column below scaled by the pivot's reciprocal; the U entries through OpenBLAS's ddot, which
 * sums four products pairwise, the L entries by a plain sum), then the triangular solves in
 * OpenBLAS's 4-row chunks: the rows already solved are subtracted with one fused
 * multiply-add chain (its GEMM kernel), the rows within a chunk one by one, each diagonal
 * entry applied as its reciprocal. Equal to numpy's result bit for bit for n = 1..6 there
 * (tests/fmus/native/test_remus_plant.py); another BLAS may round a few entries differently. */
#ifndef REMUS_SMALL_INVERSE_H
#define REMUS_SMALL_INVERSE_H

#define SMALL_INVERSE_MAX 6

/* a: n x n, row-major with row stride SMALL_INVERSE_MAX; out likewise. Returns 0, or 1
 * when a pivot is exactly zero (numpy: "Singular matrix"; out is then unspecified). */
int small_inverse(int n, const double a[][SMALL_INVERSE_MAX], double out[][SMALL_INVERSE_MAX]);

/* M^-1 computed per decoupled block (plant.remus6dof._block_inverse): the indices coupled
 * through a nonzero M[i][j] or M[j][i] form a block, inverted alone, so structural zeros stay
 * exactly zero. m and out are 6 x 6. Returns 0, or 1 when a block is singular. */
int block_inverse6(const double m[6][6], double out[6][6]);

#endif
