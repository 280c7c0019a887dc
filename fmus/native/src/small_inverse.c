/* See small_inverse.h. */
#include "small_inverse.h"

#include <math.h>

#define UNROLL 4 /* OpenBLAS's GEMM_UNROLL_M for double on x86-64: the trsm chunk height */

/* OpenBLAS's ddot over a strided vector: four products at a time summed pairwise into two
 * partial sums, the rest one by one into the first, then the two added. */
static double dot_openblas(int n, const double *x, int incx, const double *y) {
    double t1 = 0.0, t2 = 0.0;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        const double m1 = y[i] * x[i * incx], m2 = y[i + 1] * x[(i + 1) * incx];
        const double m3 = y[i + 2] * x[(i + 2) * incx], m4 = y[i + 3] * x[(i + 3) * incx];
        t1 += m1 + m3;
        t2 += m2 + m4;
    }
    for (; i < n; i++) t1 += y[i] * x[i * incx];
    return t1 + t2;
}

/* The chunks (first row, height) of a triangular solve, in the order solved. Lower (top
 * down): blocks of UNROLL, then the remainder as 2 and 1 rows. Upper (bottom up): the
 * remainder from the bottom as 1 and 2 rows, then blocks of UNROLL. Returns the count. */
static int chunks(int n, int upper, int first[], int height[]) {
    int k = 0, i, r;
    if (!upper) {
        for (r = 0; r + UNROLL <= n; r += UNROLL) first[k] = r, height[k++] = UNROLL;
        for (i = UNROLL >> 1; i > 0; i >>= 1)
            if (n & i) first[k] = r, height[k++] = i, r += i;
    } else {
        r = n;
        for (i = 1; i < UNROLL; i <<= 1)
            if (n & i) r -= i, first[k] = r, height[k++] = i;
        for (; r > 0; r -= UNROLL) first[k] = r - UNROLL, height[k++] = UNROLL;
    }
    return k;
}

int small_inverse(int n, const double a[][SMALL_INVERSE_MAX], double out[][SMALL_INVERSE_MAX]) {
    double lu[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX], inv_diag[SMALL_INVERSE_MAX];
    int ipiv[SMALL_INVERSE_MAX], first[2 * SMALL_INVERSE_MAX], height[2 * SMALL_INVERSE_MAX];
    int i, j, k, c;
    if (n < 1 || n > SMALL_INVERSE_MAX) return 1;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) lu[i][j] = a[i][j];
    /* OpenBLAS getf2: column by column */
    for (j = 0; j < n; j++) {
        double b[SMALL_INVERSE_MAX], big, r;
        int jp = j;
        for (i = 0; i < n; i++) b[i] = lu[i][j];
        for (i = 0; i < j; i++) {
            const double t = b[i];
            b[i] = b[ipiv[i]];
            b[ipiv[i]] = t;
        }
        for (i = 1; i < j; i++) b[i] -= dot_openblas(i, &lu[i][0], 1, b);
        for (i = j; i < n && j > 0; i++) {
            double s = 0.0;
            for (k = 0; k < j; k++) s += lu[i][k] * b[k];
            b[i] -= s;
        }
        big = fabs(b[j]);
        for (i = j + 1; i < n; i++) {
            if (fabs(b[i]) > big) {
                big = fabs(b[i]);
                jp = i;
            }
        }
        ipiv[j] = jp;
        for (i = 0; i < n; i++) lu[i][j] = b[i];
        if (lu[jp][j] == 0.0) return 1;
        if (jp != j) {
            for (k = 0; k <= j; k++) {
                const double t = lu[j][k];
                lu[j][k] = lu[jp][k];
                lu[jp][k] = t;
            }
        }
        r = 1.0 / lu[j][j];
        for (i = j + 1; i < n; i++) lu[i][j] *= r;
    }
    for (i = 0; i < n; i++) inv_diag[i] = 1.0 / lu[i][i];
    /* getrs: the row interchanges on the identity, then L (unit) and U, column by column */
    for (c = 0; c < n; c++) {
        double x[SMALL_INVERSE_MAX];
        int nc, q, lo = 0, hi = n;
        for (i = 0; i < n; i++) x[i] = i == c ? 1.0 : 0.0;
        for (i = 0; i < n; i++) {
            const double t = x[i];
            x[i] = x[ipiv[i]];
            x[ipiv[i]] = t;
        }
        nc = chunks(n, 0, first, height);
        for (q = 0; q < nc; q++) { /* rows 0..lo-1 are solved */
            const int f = first[q], h = height[q];
            for (i = f; i < f + h; i++) {
                double s = 0.0;
                for (k = 0; k < lo; k++) s = fma(lu[i][k], x[k], s);
                x[i] -= s;
            }
            for (i = f; i < f + h; i++)
                for (k = i + 1; k < f + h; k++) x[k] -= x[i] * lu[k][i];
            lo = f + h;
        }
        nc = chunks(n, 1, first, height);
        for (q = 0; q < nc; q++) { /* rows hi..n-1 are solved */
            const int f = first[q], h = height[q];
            for (i = f; i < f + h; i++) {
                double s = 0.0;
                for (k = hi; k < n; k++) s = fma(lu[i][k], x[k], s);
                x[i] -= s;
            }
            for (i = f + h - 1; i >= f; i--) {
                x[i] *= inv_diag[i];
                for (k = f; k < i; k++) x[k] -= x[i] * lu[k][i];
            }
            hi = f;
        }
        for (i = 0; i < n; i++) out[i][c] = x[i];
    }
    return 0;
}

int block_inverse6(const double m[6][6], double out[6][6]) {
    int seen[6] = {0, 0, 0, 0, 0, 0};
    int i, j;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) out[i][j] = 0.0;
    for (i = 0; i < 6; i++) {
        int in_block[6] = {0, 0, 0, 0, 0, 0}, todo[6], n_todo = 0, idx[6], n = 0, a, b;
        double blk[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX], inv[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX];
        if (seen[i]) continue;
        in_block[i] = 1;
        todo[n_todo++] = i;
        while (n_todo > 0) {
            int k = todo[--n_todo];
            for (j = 0; j < 6; j++) {
                if ((m[k][j] != 0.0 || m[j][k] != 0.0) && !in_block[j]) {
                    in_block[j] = 1;
                    todo[n_todo++] = j; /* each index enters once: n_todo <= 6 */
                }
            }
        }
        for (j = 0; j < 6; j++) {
            if (in_block[j]) {
                idx[n++] = j;
                seen[j] = 1;
            }
        }
        for (a = 0; a < n; a++)
            for (b = 0; b < n; b++) blk[a][b] = m[idx[a]][idx[b]];
        if (small_inverse(n, (const double(*)[SMALL_INVERSE_MAX])blk, inv) != 0) return 1;
        for (a = 0; a < n; a++)
            for (b = 0; b < n; b++) out[idx[a]][idx[b]] = inv[a][b];
    }
    return 0;
}
