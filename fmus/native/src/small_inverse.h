/* The inverse of a small dense matrix (n <= SMALL_INVERSE_MAX) as numpy.linalg.inv computes
 * it: LAPACK's dgesv on the identity, i.e. LU with partial pivoting (the first largest
 * |pivot|, the column below scaled by the pivot's reciprocal), then forward and back
 * substitution with the reciprocal of each diagonal entry. This is numpy's result bit for
 * bit for 2 x 2; for larger matrices the BLAS numpy links may sum in another order (a few
 * ulps). */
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
