/* libFuzzer harness for examples/shape_io.h memory entry points.
   Byte 0 selects the parser: 0-8 mesh readers (sio_format value), 9 volume reader (NIfTI,
   NIfTI gzip, MetaImage, NRRD by content), 10-13 inflate with wrapper AUTO, RAW, ZLIB, GZIP
   (14-15: the same into a 64-byte buffer, the capacity path). The mesh selectors also run
   sio_read_points_mem (count, then the points) and abort unless it agrees with sio_read_mesh_mem.
   Build and run: make fuzz-io  (clang -fsanitize=fuzzer,address,undefined). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#define SIO_MAX_ELEMENTS ((size_t)1 << 22)   /* keep hostile-but-valid inputs small */
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    unsigned char *buf; size_t n; int sel; sio_error err;
    if (size < 1) return 0;
    sel = data[0] % 16;
    n = size - 1;
    buf = (unsigned char *)malloc(n ? n : 1);          /* exact size: overreads are caught */
    if (!buf) return 0;
    memcpy(buf, data + 1, n);
    if (sel <= 8) {
        sio_mesh m; sio_result rm = sio_read_mesh_mem(&m, buf, n, (sio_format)sel, &err);
        {   /* sio_read_points_mem (0.3.0) must agree: code, message, points */
            sio_error e2; size_t nv = 0, nv2 = 0; sio_real *pv = NULL;
            sio_result rp = sio_read_points_mem(NULL, 0, &nv, buf, n, (sio_format)sel, &e2);
            if (rp == SIO_ERR_CAPACITY) {
                pv = (sio_real *)malloc(3 * nv * sizeof(sio_real));
                if (!pv) abort();
                rp = sio_read_points_mem(pv, nv, &nv2, buf, n, (sio_format)sel, &e2);
                if (rp == SIO_OK && nv2 != nv) abort();
            }
            if (rp != rm || strcmp(e2.msg, err.msg) != 0 || e2.line != err.line || e2.offset != err.offset) abort();
            if (rm == SIO_OK && (nv2 != m.nv || (nv2 && memcmp(pv, m.v, 3 * nv2 * sizeof(sio_real)) != 0))) abort();
            free(pv);
        }
        if (rm == SIO_OK) {
            int f;
            for (f = 1; f <= 8; f++) {   /* whatever parses must write and parse again identically */
                void *out; size_t on; sio_mesh b;
                if (sio_write_mesh_mem(&out, &on, &m, (sio_format)f, &err) != SIO_OK) continue;
                if (sio_read_mesh_mem(&b, out, on, (sio_format)f, &err) != SIO_OK) abort();
                if (f != SIO_STL && f != SIO_STL_ASCII && (b.nv != m.nv || b.nt != m.nt)) abort();
                sio_mesh_free(&b);
                sio_free(out);
            }
            sio_mesh_free(&m);
        }
    } else if (sel == 9) {
        sio_volume v;
        if (sio_read_volume_mem(&v, buf, n, &err) == SIO_OK) sio_volume_free(&v);
    } else {
        static unsigned char out[1 << 16]; size_t got, used;
        int wrapper = sel <= 13 ? sel - 10 : (sel == 14 ? SIO_INFLATE_AUTO : SIO_INFLATE_RAW);
        if (sio_inflate(out, sel <= 13 ? sizeof out : 64, &got, buf, n, wrapper, &used, &err) == SIO_OK
            && (used > n || got > sizeof out)) abort();
    }
    free(buf);
    return 0;
}
