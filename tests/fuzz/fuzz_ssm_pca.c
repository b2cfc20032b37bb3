/* libFuzzer target for ssm_pca.h: the model loader from memory (round trip when it accepts),
   and the numeric entry points on raw bytes read as reals (NaN and huge values must give a
   code, never a crash).  make fuzz-ssm-pca [FUZZ_SSM_TIME=60] */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    ssm_model m;
    if (size == 0) return 0;
    if (ssm_model_load_mem(&m, data, size, NULL) == SSM_OK) {
        size_t n = ssm_model_save_size(&m), w = 0;
        unsigned char *buf = (unsigned char *)malloc(n ? n : 1);
        if (buf && ssm_model_save_mem(&m, buf, n, &w) == SSM_OK) {
            if (w != size || memcmp(buf, data, size) != 0) abort();   /* reload + save: same bytes */
        }
        if (m.n_modes) {
            ssm_real *b = (ssm_real *)malloc(m.n_modes * sizeof(ssm_real));
            ssm_real *x = (ssm_real *)malloc(3 * m.n_points * sizeof(ssm_real));
            ssm_rng r; ssm_rng_seed(&r, 1);
            if (b && x) {
                (void)ssm_sample(&m, x, b, m.n_modes, SSM_SAMPLE_GAUSSIAN, &r);
                (void)ssm_project(&m, b, m.n_modes, NULL, x, NULL, NULL);
            }
            free(b); free(x);
        }
        free(buf);
        ssm_model_free(&m);
        return 0;
    }
    /* raw reals: K = 2 + data[0] % 4 shapes of N points */
    {
        size_t K = 2 + (size_t)(data[0] % 4), nreal = (size - 1) / sizeof(double), N = nreal / (3 * K), i;
        ssm_real *X;
        if (N == 0 || N > 256) return 0;
        X = (ssm_real *)malloc(K * 3 * N * sizeof(ssm_real));
        if (!X) return 0;
        for (i = 0; i < K * 3 * N; ++i) { double v; memcpy(&v, data + 1 + i * sizeof(double), sizeof v); X[i] = (ssm_real)v; }
        if (ssm_model_fit(&m, NULL, NULL, X, K, N, NULL, NULL) == SSM_OK) {
            ssm_real b[8];
            (void)ssm_project(&m, b, m.n_modes < 8 ? m.n_modes : 8, NULL, X, NULL, NULL);
            ssm_model_free(&m);
        }
        if (K >= 3) {
            ssm_eval_params ep; ssm_eval_result er; double g[2];
            memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er);
            ep.n_samples = 16; er.gen_mm = g; er.spec_mm = g + 1;
            (void)ssm_evaluate(&er, X, K, N, NULL, 1, &ep, NULL);
        }
        free(X);
    }
    return 0;
}
