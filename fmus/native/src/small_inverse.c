/* See small_inverse.h. */
#include "small_inverse.h"

#include <math.h>

int small_inverse(int n, const double a[][SMALL_INVERSE_MAX], double out[][SMALL_INVERSE_MAX]) {
    double lu[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX];
    int ipiv[SMALL_INVERSE_MAX];
    int i, j, k, c;
    if (n < 1 || n > SMALL_INVERSE_MAX) return 1;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) lu[i][j] = a[i][j];
    /* right-looking LU with partial pivoting, L unit lower below the diagonal */
    for (j = 0; j < n; j++) {
        int jp = j;
        double big = fabs(lu[j][j]), r;
        for (i = j + 1; i < n; i++) {
            if (fabs(lu[i][j]) > big) {
                big = fabs(lu[i][j]);
                jp = i;
            }
        }
        ipiv[j] = jp;
        if (lu[jp][j] == 0.0) return 1;
        if (jp != j) {
            for (k = 0; k < n; k++) {
                double t = lu[j][k];
                lu[j][k] = lu[jp][k];
                lu[jp][k] = t;
            }
        }
        r = 1.0 / lu[j][j];
        for (i = j + 1; i < n; i++) lu[i][j] *= r;
        for (i = j + 1; i < n; i++)
            for (k = j + 1; k < n; k++) lu[i][k] -= lu[i][j] * lu[j][k];
    }
    /* solve L U X = P I, column by column */
    for (c = 0; c < n; c++) {
        double x[SMALL_INVERSE_MAX];
        for (i = 0; i < n; i++) x[i] = i == c ? 1.0 : 0.0;
        /* the row interchanges applied to the identity's column */
        {
            double col[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX];
            for (i = 0; i < n; i++)
                for (k = 0; k < n; k++) col[i][k] = i == k ? 1.0 : 0.0;
            for (i = 0; i < n; i++) {
                int p = ipiv[i];
                for (k = 0; k < n; k++) {
                    double t = col[i][k];
                    col[i][k] = col[p][k];
                    col[p][k] = t;
                }
            }
            for (i = 0; i < n; i++) x[i] = col[i][c];
        }
        for (i = 0; i < n; i++)
            for (k = i + 1; k < n; k++) x[k] -= lu[k][i] * x[i];
        for (i = n - 1; i >= 0; i--) {
            x[i] = x[i] * (1.0 / lu[i][i]);
            for (k = 0; k < i; k++) x[k] -= lu[k][i] * x[i];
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
