/* shape_io.h - v0.3.0 - mesh and volume file formats for shapekit - MIT licence, see end

   Do this in ONE .c file:    #define SHAPE_IO_IMPLEMENTATION
                              #include "shape_io.h"
   Other files just #include "shape_io.h".  Measured speeds and how to rerun them: docs/shape_io.md.

   CONTENTS  usage, what it does, world convention, options, memory, limits, errors, threading,
             cost, changes

   USAGE
     sio_mesh m; sio_volume v; sio_error err;
     if (sio_read_mesh_file(&m, "femur.stl", &err) != SIO_OK) { puts(err.msg); return 1; }
     // m.nv points in m.v (xyz interleaved), m.nt counter-clockwise triangles in m.t
     if (sio_write_mesh_file("femur.vtk", &m, SIO_AUTO, &err) != SIO_OK) puts(err.msg);
     sio_mesh_free(&m);
     if (sio_read_volume_file(&v, "labels.nii.gz", &err) != SIO_OK) { puts(err.msg); return 1; }
     // v.data: v.nx * v.ny * v.nz floats, x fastest; world = origin + direction (spacing .* i)
     sio_write_nifti_file("copy.nii.gz", &v, 2, 1, &err);   // uint8, gzip
     sio_volume_free(&v);
     // from memory: sio_read_mesh_mem / sio_read_volume_mem; own allocator: the _ex forms
     // many corresponded shapes: points only, straight into the caller's K x 3N rows, one
     // file buffer reused (0.3.0; the first file's count sizes X, CAPACITY if a file has more)
     sio_reader rd = {0}; size_t nv;
     for (k = 1; k < K; k++)
         if (sio_read_points_file(&rd, path[k], X + 3 * N * k, N, &nv, &err) != SIO_OK || nv != N) ...
     sio_reader_free(&rd);

   WHAT IT DOES
     Meshes (triangles, CCW, uint32 indices, points xyz interleaved):
       VTK legacy POLYDATA   read ASCII and BINARY, POINTS of any type, POLYGONS / TRIANGLE_STRIPS
                             (legacy and VTK 5.1 OFFSETS/CONNECTIVITY), LINES / VERTICES (points
                             kept), the first 1-component POINT_DATA SCALARS; other attributes
                             skipped. Write ASCII or BINARY, double points, optional SCALARS.
       PLY                   ASCII, binary LE and BE, any property order and type, extra ones
                             ignored; write binary LE or ASCII (float x y z, list uchar int).
       STL                   ASCII and binary; corners welded exactly by position (hash).
       OBJ                   v / f (v, v/vt, v//vn, v/vt/vn, negative indices); rest ignored.
       OFF                   OFF / COFF / NOFF, extra per-vertex or per-face values ignored.
       Polygons with more than 3 corners are fan-triangulated; fewer are dropped.
     Volumes (float voxels, x fastest): NIfTI-1 .nii / .nii.gz (own inflate, no zlib),
       MetaImage .mha / .mhd + .raw / .zraw, NRRD (raw, gzip, ascii; attached or detached);
       NIfTI-1 writer (uint8, int16, float32, optional gzip by an own fixed-Huffman deflate).
     sio_inflate / sio_crc32 / sio_gzip_mem are usable alone.

   WORLD CONVENTION (volumes)
     world = origin + direction * (spacing .* index), direction columns the axis unit vectors.
     Output is RAS+ (NIfTI's world): NIfTI sform/qform as stored; MetaImage / NRRD, which ITK
     writes in LPS, get x and y negated; NRRD with an explicit RAS space is kept. So the statismo
     femur volumes land on the femur meshes (tested). SIO_WORLD_LPS gives LPS everywhere.

   OPTIONS (define before including the implementation)
     SHAPE_IO_STATIC          all functions static, private to the file (implies
                              SHAPE_IO_IMPLEMENTATION)
     SHAPE_IO_USE_FLOAT       (or SHAPEKIT_USE_FLOAT) sio_real is float instead of double
     SHAPE_IO_NO_MALLOC       removes every allocating function: what remains is sio_inflate,
                              sio_crc32, sio_format_from_path, sio_result_string
     SHAPE_IO_MALLOC(n,u) + SHAPE_IO_FREE(p,u)   default allocator (both or neither); u is the
                              sio_allocator's user pointer, NULL with none
     SHAPE_IO_ASSERT(x)       programmer-error checks (default assert)
     SIO_NO_STDIO             removes the file functions (snprintf is still used for text)
     SIO_MAX_ELEMENTS         largest vertex / triangle / voxel count accepted (default 2^28)

   MEMORY (peak, besides the result)
     Every allocating call has an _ex form with a const sio_allocator * last (NULL = default);
     a sio_mesh / sio_volume keeps a copy of the allocator it was read with, so sio_mesh_free /
     sio_volume_free need nothing else. Buffers handed back (void **out) go to sio_free, or to
     sio_free_ex with the same allocator.
     readers: the file bytes (file wrappers) + growable arrays up to 2x the result + for cells
       8 bytes per connectivity entry; STL 24 bytes per corner + an 8-byte hash per corner;
       volumes the decompressed file + the float voxels.
     points readers (sio_read_points_*): binary VTK with legacy cells nothing (a 3 KiB stack
       block), ASCII or VTK 5.1 cells 8 bytes per value while checked; the file bytes in the
       sio_reader, kept between calls; other formats their mesh reader's, then a copy into v.
     writers: the output bytes (grown by doubling); sio_gzip_mem 256 KiB of match tables.
     stack: sio_inflate ~6 KiB of Huffman tables, sio_crc32 4 KiB; no recursion beyond one
       level (gzip around a volume).

   LIMITS AND CHOICES
     OBJ faces may only use vertices defined above them. NIfTI files with 4 or more dimensions
     give their first 3-D volume. Non-finite voxels are refused, as are coordinates beyond float
     range on PLY / binary STL write. The NIfTI writer needs an orthonormal direction matrix
     (det -1 is stored with qfac = -1). Counts in headers are checked against the bytes left
     before anything is allocated.

   ERRORS (numbers from the project's one table, docs/conventions.md)
     Every fallible call returns sio_result: OK 0, ARG -1, NOMEM -2, NONFINITE -3, CAPACITY -10
     (sio_inflate's cap), RANGE -13, LIMIT -14, MALFORMED -16, TRUNCATED -17, CHECKSUM -18,
     UNSUPPORTED -20, FORMAT -21, IO -22; with err != NULL, err->msg names the line (text) or
     byte offset (binary) of the problem, also in err->line / err->offset (0 when not
     applicable). Nothing here asserts on bad data.

   THREADING   no globals; every function is reentrant.

   COST        linear in the file size. One core, gcc 12 -O2: inflate 230-1270 MB/s of output,
               sio_gzip_mem 29-310 MB/s (random bytes to a 256^3 label volume, docs/shape_io.md).
               Binary VTK points through sio_read_points_file: 200 files of 40962 double points
               (197 MB) into one K x 3N matrix in 0.08-0.13 s, 1.5-2.5 GB/s (0.2.1's
               sio_read_mesh_file + a copy: 2.4-3.2 s, page faults of per-file buffers most of it);
               ASCII (%.17g) 3.6 s for the same points, strtod most of it (docs/ssm_pca.md).

   CHANGES
     0.3.0  (2026-12-18) sio_read_points_mem(_ex) / sio_read_points_file + sio_reader: a mesh
            file's vertices into the caller's array (CAPACITY with the count when it holds
            more), one file buffer reused across files; VTK parsed straight into it, cells and
            attributes checked (same codes and messages as sio_read_mesh_mem, tested on every
            prefix and fuzzed against it) but not kept. Binary values of VTK (and so every
            binary VTK read) decoded in bulk, the type and byte order chosen once per array;
            VTK points no longer go through a temporary double array. Results unchanged.
     0.2.1  (2026-12-17) NIfTI: a pixdim of a used axis that is zero, negative or not finite is
            SIO_ERR_MALFORMED naming the field when the file has neither qform nor sform (it was
            taken as 1 mm), and a non-finite one under a qform too. Error texts give the limit's
            number instead of the macro's name (SIO_MAX_ELEMENTS); sio_result_string(LIMIT) is the
            table's sentence alone. The file readers' err->msg no longer starts with the path
            (every caller names the file already: "x.nii.gz: x.nii.gz: ..." in the tool).
     0.2.0  (2026-12-17) Result codes to the project table: MALFORMED -4 -> -16, TRUNCATED
            -5 -> -17, RANGE -6 -> -13, LIMIT -7 -> -14, UNSUPPORTED -8 -> -20, IO -9 -> -22,
            CHECKSUM -10 -> -18, FORMAT -11 -> -21; sio_inflate's "output exceeds cap" is
            SIO_ERR_CAPACITY (-10), no longer LIMIT. Allocator: sio_allocator and an _ex form of
            every allocating call; sio_mesh and sio_volume gain an alloc field (zeroed = default,
            so memset-initialised structs work as before). SHAPE_IO_STATIC implies the
            implementation (prototypes no longer hidden). Version macros _MAJOR/_MINOR/_PATCH
            (SHAPE_IO_VERSION keeps its form: 200). Same files read and written bit for bit.
     0.1.0  first version: VTK, PLY, STL, OBJ, OFF meshes; NIfTI-1, MetaImage, NRRD volumes;
            inflate / fixed-Huffman deflate.
*/
#ifndef SHAPE_IO_H
#define SHAPE_IO_H
#include <stddef.h>
#include <stdint.h>

#define SHAPE_IO_VERSION_MAJOR 0
#define SHAPE_IO_VERSION_MINOR 3
#define SHAPE_IO_VERSION_PATCH 0
#define SHAPE_IO_VERSION (SHAPE_IO_VERSION_MAJOR * 10000 + SHAPE_IO_VERSION_MINOR * 100 + SHAPE_IO_VERSION_PATCH)

/* a static copy has nothing to link against: SHAPE_IO_STATIC brings the implementation along */
#if defined(SHAPE_IO_STATIC) && !defined(SHAPE_IO_IMPLEMENTATION)
#  define SHAPE_IO_IMPLEMENTATION
#endif
#ifndef SHAPE_IO_DEF
#  ifdef SHAPE_IO_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define SHAPE_IO_DEF static __attribute__((unused))
#    else
#      define SHAPE_IO_DEF static
#    endif
#  else
#    define SHAPE_IO_DEF extern
#  endif
#endif

#if defined(SHAPE_IO_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float sio_real;
#else
typedef double sio_real;
#endif

#ifndef SIO_MAX_ELEMENTS
#define SIO_MAX_ELEMENTS ((size_t)1 << 28)
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The numbers are the project's one table (docs/conventions.md): the same under every prefix. */
typedef enum sio_result {
    SIO_OK = 0,
    SIO_ERR_ARG = -1,          /* bad argument (NULL, unknown format, bad datatype) */
    SIO_ERR_NOMEM = -2,        /* allocation failed */
    SIO_ERR_NONFINITE = -3,    /* NaN or infinite coordinate / voxel */
    SIO_ERR_CAPACITY = -10,    /* sio_inflate: the output does not fit in cap */
    SIO_ERR_RANGE = -13,       /* index out of range, value not representable */
    SIO_ERR_LIMIT = -14,       /* count above SIO_MAX_ELEMENTS (or a file above 4 GiB) */
    SIO_ERR_MALFORMED = -16,   /* syntax error, bad token, inconsistent header */
    SIO_ERR_TRUNCATED = -17,   /* data ends before the header says it should */
    SIO_ERR_CHECKSUM = -18,    /* CRC32 / Adler-32 / ISIZE mismatch */
    SIO_ERR_UNSUPPORTED = -20, /* valid file using a feature not implemented here */
    SIO_ERR_FORMAT = -21,      /* format not recognised */
    SIO_ERR_IO = -22           /* open, read, write or rename failed */
} sio_result;

/* Optional allocator of the _ex calls; NULL (or alloc == NULL) uses SHAPE_IO_MALLOC/FREE. */
typedef struct sio_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} sio_allocator;

typedef struct sio_error { char msg[256]; size_t line; size_t offset; } sio_error;

typedef enum sio_format {
    SIO_AUTO = 0, SIO_VTK, SIO_VTK_ASCII, SIO_PLY, SIO_PLY_ASCII, SIO_STL, SIO_STL_ASCII,
    SIO_OBJ, SIO_OFF
} sio_format; /* for writing, SIO_VTK = binary, SIO_PLY = binary little-endian, SIO_STL = binary */

/* Readers fill a whole sio_mesh / sio_volume, alloc included (a copy of the allocator it was
   read with, so sio_mesh_free / sio_volume_free need nothing else). Writers read the arrays
   only: zero the struct (alloc zeroed = the default allocator) and set the fields. */
typedef struct sio_mesh {
    size_t nv, nt;
    sio_real *v;           /* 3*nv */
    uint32_t *t;           /* 3*nt */
    sio_real *scalars;     /* nv or NULL */
    char scalars_name[64];
    sio_allocator alloc;   /* what v, t, scalars came from (readers set it) */
} sio_mesh;

typedef struct sio_volume {
    size_t nx, ny, nz;
    float *data;           /* nx*ny*nz, x fastest, scaled values (scl_slope/inter applied) */
    double spacing[3], origin[3];
    double direction[9];   /* row-major 3x3; column j = unit vector of axis j (RAS, see top) */
    sio_allocator alloc;   /* what data came from (readers set it) */
} sio_volume;

enum { SIO_INFLATE_AUTO = 0, SIO_INFLATE_RAW = 1, SIO_INFLATE_ZLIB = 2, SIO_INFLATE_GZIP = 3 };

/* Decode a deflate stream (raw, zlib or gzip; AUTO sniffs the wrapper) into out[0..cap).
   *out_size = bytes produced; *in_used (may be NULL) = bytes consumed. SIO_ERR_CAPACITY if
   the output would exceed cap. Checks gzip CRC32 + ISIZE and zlib Adler-32. No allocation. */
SHAPE_IO_DEF sio_result sio_inflate(void *out, size_t cap, size_t *out_size, const void *in,
                                    size_t in_size, int wrapper, size_t *in_used, sio_error *err);
SHAPE_IO_DEF uint32_t sio_crc32(uint32_t crc, const void *data, size_t n); /* start with crc = 0 */
SHAPE_IO_DEF sio_format sio_format_from_path(const char *path);  /* by extension, SIO_AUTO if unknown */
SHAPE_IO_DEF const char *sio_result_string(sio_result r);   /* never NULL */

#ifndef SHAPE_IO_NO_MALLOC
/* Every allocating call has an _ex form taking an optional allocator last (NULL = default); the
   plain name is the NULL form. A buffer handed back (void **out) is freed with sio_free, or
   with sio_free_ex and the same allocator. */
/* Meshes. fmt = SIO_AUTO sniffs the content; *_ASCII and the binary names read both flavours. */
SHAPE_IO_DEF sio_result sio_read_mesh_mem(sio_mesh *m, const void *data, size_t size, sio_format fmt, sio_error *err);
SHAPE_IO_DEF sio_result sio_read_mesh_mem_ex(sio_mesh *m, const void *data, size_t size, sio_format fmt, sio_error *err,
                                             const sio_allocator *a);
/* Points only (0.3.0), for many corresponded shapes: the file's vertices into the caller's v
   (room for cap points, 3 cap reals), *nv = its point count; SIO_ERR_CAPACITY with *nv written
   when it has more than cap (v may be NULL with cap 0 to learn the count). Everything else in
   the file is checked as sio_read_mesh_mem checks it (same codes, same messages) but not kept.
   VTK is parsed straight into v (binary with legacy cells: no allocation at all; ASCII and
   VTK 5.1 OFFSETS/CONNECTIVITY: 8 bytes per value while it is checked; CAPACITY is known at
   POINTS, before the rest is read); the other formats go through a sio_mesh and a copy. */
SHAPE_IO_DEF sio_result sio_read_points_mem(sio_real *v, size_t cap, size_t *nv, const void *data, size_t size,
                                            sio_format fmt, sio_error *err);
SHAPE_IO_DEF sio_result sio_read_points_mem_ex(sio_real *v, size_t cap, size_t *nv, const void *data, size_t size,
                                               sio_format fmt, sio_error *err, const sio_allocator *a);
SHAPE_IO_DEF sio_result sio_write_mesh_mem(void **out, size_t *out_size, const sio_mesh *m, sio_format fmt, sio_error *err);
SHAPE_IO_DEF sio_result sio_write_mesh_mem_ex(void **out, size_t *out_size, const sio_mesh *m, sio_format fmt, sio_error *err,
                                              const sio_allocator *a);
SHAPE_IO_DEF void sio_mesh_free(sio_mesh *m);
SHAPE_IO_DEF void sio_free(void *p);
SHAPE_IO_DEF void sio_free_ex(void *p, const sio_allocator *a);
/* Volumes: NIfTI-1 (.nii, gzip'ed or not), MetaImage with LOCAL data, NRRD with attached data. */
SHAPE_IO_DEF sio_result sio_read_volume_mem(sio_volume *v, const void *data, size_t size, sio_error *err);
SHAPE_IO_DEF sio_result sio_read_volume_mem_ex(sio_volume *v, const void *data, size_t size, sio_error *err,
                                               const sio_allocator *a);
/* datatype_code 2 = uint8, 4 = int16, 16 = float32; integer types need integral in-range values. */
SHAPE_IO_DEF sio_result sio_write_nifti_mem(void **out, size_t *out_size, const sio_volume *v, int datatype_code, int gzip, sio_error *err);
SHAPE_IO_DEF sio_result sio_write_nifti_mem_ex(void **out, size_t *out_size, const sio_volume *v, int datatype_code, int gzip,
                                               sio_error *err, const sio_allocator *a);
SHAPE_IO_DEF void sio_volume_free(sio_volume *v);
/* gzip (deflate with fixed Huffman codes and greedy LZ77) of data; free with sio_free. */
SHAPE_IO_DEF sio_result sio_gzip_mem(void **out, size_t *out_size, const void *data, size_t size, sio_error *err);
SHAPE_IO_DEF sio_result sio_gzip_mem_ex(void **out, size_t *out_size, const void *data, size_t size, sio_error *err,
                                        const sio_allocator *a);
#ifndef SIO_NO_STDIO
SHAPE_IO_DEF sio_result sio_read_mesh_file(sio_mesh *m, const char *path, sio_error *err); /* format from content, then extension */
SHAPE_IO_DEF sio_result sio_write_mesh_file(const char *path, const sio_mesh *m, sio_format fmt, sio_error *err); /* atomic; SIO_AUTO: from extension */
SHAPE_IO_DEF sio_result sio_read_volume_file(sio_volume *v, const char *path, sio_error *err); /* also .mhd + data file, detached .nhdr */
SHAPE_IO_DEF sio_result sio_write_nifti_file(const char *path, const sio_volume *v, int datatype_code, int gzip, sio_error *err); /* atomic */
SHAPE_IO_DEF sio_result sio_read_mesh_file_ex(sio_mesh *m, const char *path, sio_error *err, const sio_allocator *a);
/* sio_read_points_mem on a file's bytes, read in one fread into rd's buffer, which is kept for
   the next call (it grows to the largest file, never shrinks); rd NULL: a buffer for this call
   only. A zeroed sio_reader is empty and uses the default allocator (set rd->alloc for another);
   sio_reader_free releases the buffer. (0.3.0) */
typedef struct sio_reader { unsigned char *buf; size_t cap; sio_allocator alloc; } sio_reader;
SHAPE_IO_DEF sio_result sio_read_points_file(sio_reader *rd, const char *path, sio_real *v, size_t cap, size_t *nv,
                                             sio_error *err);
SHAPE_IO_DEF void sio_reader_free(sio_reader *rd);
SHAPE_IO_DEF sio_result sio_write_mesh_file_ex(const char *path, const sio_mesh *m, sio_format fmt, sio_error *err,
                                               const sio_allocator *a);
SHAPE_IO_DEF sio_result sio_read_volume_file_ex(sio_volume *v, const char *path, sio_error *err, const sio_allocator *a);
SHAPE_IO_DEF sio_result sio_write_nifti_file_ex(const char *path, const sio_volume *v, int datatype_code, int gzip,
                                                sio_error *err, const sio_allocator *a);
#endif
#endif

#ifdef __cplusplus
}
#endif
#endif /* SHAPE_IO_H */

#if defined(SHAPE_IO_IMPLEMENTATION) && !defined(SHAPE_IO__IMPLEMENTED)
#define SHAPE_IO__IMPLEMENTED

#include <string.h>
#include <stdarg.h>
#include <stdio.h>   /* snprintf / vsnprintf (and FILE unless SIO_NO_STDIO) */
#include <stdlib.h>  /* strtod */
#include <math.h>

#if defined(SHAPE_IO_MALLOC) != defined(SHAPE_IO_FREE)
#error "shape_io.h: define both SHAPE_IO_MALLOC and SHAPE_IO_FREE, or neither"
#endif
#ifndef SHAPE_IO_MALLOC
#define SHAPE_IO_MALLOC(n, u) ((void)(u), malloc(n))
#define SHAPE_IO_FREE(p, u) ((void)(u), free(p))
#endif
#ifndef SHAPE_IO_ASSERT
#include <assert.h>
#define SHAPE_IO_ASSERT(x) assert(x)
#endif

#if defined(__GNUC__) || defined(__clang__)
#define SIO__PRIV static __attribute__((unused))
#define SIO__FMT(a, b) __attribute__((format(printf, a, b)))
#else
#define SIO__PRIV static
#define SIO__FMT(a, b)
#endif

SHAPE_IO_DEF const char *sio_result_string(sio_result r)
{
    switch (r) {
    case SIO_OK: return "success";
    case SIO_ERR_ARG: return "invalid argument";
    case SIO_ERR_NOMEM: return "out of memory";
    case SIO_ERR_NONFINITE: return "input contains NaN or infinity";
    case SIO_ERR_CAPACITY: return "output buffer too small";
    case SIO_ERR_RANGE: return "value out of range: an index or a value the format cannot hold";
    case SIO_ERR_LIMIT: return "count above the configured limit";
    case SIO_ERR_MALFORMED: return "malformed data";
    case SIO_ERR_TRUNCATED: return "truncated data: the file ends before its header says";
    case SIO_ERR_CHECKSUM: return "checksum mismatch";
    case SIO_ERR_UNSUPPORTED: return "unsupported feature of a valid file";
    case SIO_ERR_FORMAT: return "unrecognised format";
    case SIO_ERR_IO: return "input/output error";
    }
    return "unknown sio_result";
}

/* Fill err: "line N: ..." for text positions, "byte N: ..." for binary ones. */
SIO__PRIV SIO__FMT(5, 6) sio_result sio__fail(sio_error *err, sio_result code, size_t line, size_t offset, const char *fmt, ...)
{
    if (err) {
        va_list ap; int k = 0;
        err->line = line; err->offset = offset;
        if (line) k = snprintf(err->msg, sizeof err->msg, "line %lu: ", (unsigned long)line);
        else if (offset) k = snprintf(err->msg, sizeof err->msg, "byte %lu: ", (unsigned long)offset);
        if (k < 0) k = 0;
        va_start(ap, fmt);
        vsnprintf(err->msg + k, sizeof err->msg - (size_t)k, fmt, ap);
        va_end(ap);
    }
    return code;
}

SHAPE_IO_DEF uint32_t sio_crc32(uint32_t crc, const void *data, size_t n)
{
    uint32_t tab[4][256]; const unsigned char *p = (const unsigned char *)data; size_t i; int k;
    for (i = 0; i < 256; i++) { /* reflected polynomial 0xEDB88320 (RFC 1952 section 8) */
        uint32_t c = (uint32_t)i;
        for (k = 0; k < 8; k++) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        tab[0][i] = c;
    }
    for (i = 0; i < 256; i++) for (k = 1; k < 4; k++) tab[k][i] = (tab[k - 1][i] >> 8) ^ tab[0][tab[k - 1][i] & 0xFF];
    crc = ~crc;
    for (; n >= 4; n -= 4, p += 4) {   /* four bytes per step ("slicing by 4") */
        crc ^= (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
        crc = tab[3][crc & 0xFF] ^ tab[2][(crc >> 8) & 0xFF] ^ tab[1][(crc >> 16) & 0xFF] ^ tab[0][crc >> 24];
    }
    for (i = 0; i < n; i++) crc = tab[0][(crc ^ p[i]) & 0xFF] ^ (crc >> 8);
    return ~crc;
}

SIO__PRIV int sio__lower(int c) { return (c >= 'A' && c <= 'Z') ? c + 32 : c; }
SIO__PRIV int sio__ieq(const char *a, size_t na, const char *b) /* a[0..na) == b, ignoring case */
{
    size_t i;
    for (i = 0; i < na; i++) if (!b[i] || sio__lower((unsigned char)a[i]) != sio__lower((unsigned char)b[i])) return 0;
    return b[na] == 0;
}
SIO__PRIV int sio__ends_with(const char *s, const char *suf)
{
    size_t n = strlen(s), k = strlen(suf);
    return n >= k && sio__ieq(s + n - k, k, suf);
}

SHAPE_IO_DEF sio_format sio_format_from_path(const char *path)
{
    if (!path) return SIO_AUTO;
    if (sio__ends_with(path, ".vtk")) return SIO_VTK;
    if (sio__ends_with(path, ".ply")) return SIO_PLY;
    if (sio__ends_with(path, ".stl")) return SIO_STL;
    if (sio__ends_with(path, ".obj")) return SIO_OBJ;
    if (sio__ends_with(path, ".off")) return SIO_OFF;
    return SIO_AUTO;
}

/* ---------------------------------------------------------------- inflate (RFC 1950/1951/1952) */
typedef struct sio__huff {
    uint16_t fast[1 << 10];   /* (symbol << 4) | length for codes <= 10 bits, 0 = slow path */
    uint16_t count[16];       /* codes per length */
    uint16_t sym[320];        /* symbols ordered by code */
} sio__huff;

typedef struct sio__bits {
    const unsigned char *in; size_t n, pos; uint64_t buf; int cnt; size_t pad;
} sio__bits;

static void sio__bits_fill(sio__bits *b)
{
    while (b->cnt <= 56) {
        if (b->pos < b->n) b->buf |= (uint64_t)b->in[b->pos++] << b->cnt;
        else b->pad++;
        b->cnt += 8;
    }
}
static uint32_t sio__bits_get(sio__bits *b, int k)
{
    uint32_t v;
    if (k == 0) return 0;
    if (b->cnt < k) sio__bits_fill(b);
    v = (uint32_t)(b->buf & (((uint64_t)1 << k) - 1));
    b->buf >>= k; b->cnt -= k;
    return v;
}
/* bits consumed past the real end of input (zero padding)? */
static int sio__bits_over(const sio__bits *b) { return (size_t)b->cnt < b->pad * 8; }

/* Build canonical Huffman decoding tables from code lengths (RFC 1951 3.2.2).
   Returns 0 on success, -1 if over-subscribed. Incomplete codes are allowed (an unused code
   is reported when met). */
static int sio__huff_build(sio__huff *h, const unsigned char *len, int n)
{
    uint16_t offs[16]; int i, left = 1, code = 0, l;
    memset(h->count, 0, sizeof h->count);
    memset(h->fast, 0, sizeof h->fast);
    for (i = 0; i < n; i++) h->count[len[i]]++;
    h->count[0] = 0;
    for (l = 1; l < 16; l++) { left <<= 1; left -= h->count[l]; if (left < 0) return -1; }
    offs[1] = 0;
    for (l = 1; l < 15; l++) offs[l + 1] = (uint16_t)(offs[l] + h->count[l]);
    for (i = 0; i < n; i++) if (len[i]) h->sym[offs[len[i]]++] = (uint16_t)i;
    /* fast table: walk codes in canonical order */
    {
        int idx = 0; code = 0;
        for (l = 1; l <= 10; l++) {
            int c;
            for (c = 0; c < h->count[l]; c++, idx++, code++) {
                int r = 0, k, s = h->sym[idx];
                for (k = 0; k < l; k++) r |= ((code >> k) & 1) << (l - 1 - k);
                for (k = r; k < (1 << 10); k += 1 << l) h->fast[k] = (uint16_t)((s << 4) | l);
            }
            code <<= 1;
        }
    }
    return 0;
}

static int sio__huff_decode(sio__bits *b, const sio__huff *h)
{
    int code = 0, first = 0, index = 0, l;
    uint16_t e;
    if (b->cnt < 15) sio__bits_fill(b);
    e = h->fast[b->buf & 1023];
    if (e) { int k = e & 15; b->buf >>= k; b->cnt -= k; return e >> 4; }
    for (l = 1; l < 16; l++) {   /* canonical decode, one bit at a time (codes are MSB first) */
        int cnt;
        code |= (int)(b->buf & 1); b->buf >>= 1; b->cnt--;
        cnt = h->count[l];
        if (code - first < cnt) return h->sym[index + code - first];
        index += cnt; first += cnt; first <<= 1; code <<= 1;
    }
    return -1;
}

static const uint16_t sio__len_base[29] = {3,4,5,6,7,8,9,10,11,13,15,17,19,23,27,31,35,43,51,59,67,83,99,115,131,163,195,227,258};
static const unsigned char sio__len_extra[29] = {0,0,0,0,0,0,0,0,1,1,1,1,2,2,2,2,3,3,3,3,4,4,4,4,5,5,5,5,0};
static const uint16_t sio__dist_base[30] = {1,2,3,4,5,7,9,13,17,25,33,49,65,97,129,193,257,385,513,769,1025,1537,2049,3073,4097,6145,8193,12289,16385,24577};
static const unsigned char sio__dist_extra[30] = {0,0,0,0,1,1,2,2,3,3,4,4,5,5,6,6,7,7,8,8,9,9,10,10,11,11,12,12,13,13};

typedef struct sio__inflate_state { sio__huff lit, dist; unsigned char lens[320]; } sio__inflate_state;

static sio_result sio__inflate_raw(sio__inflate_state *st, unsigned char *out, size_t cap, size_t *outn,
                                   sio__bits *b, size_t base, sio_error *err)
{
    size_t o = 0; int final;
    do {
        int type;
        final = (int)sio__bits_get(b, 1);
        type = (int)sio__bits_get(b, 2);
        if (sio__bits_over(b)) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + b->n, "deflate stream ends inside a block header");
        if (type == 0) {
            size_t len, nlen, at;
            sio__bits_get(b, b->cnt & 7);              /* to a byte boundary */
            if (sio__bits_over(b)) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + b->n, "deflate stream truncated");
            b->pos -= (size_t)(b->cnt >> 3) - b->pad;   /* give the buffered whole bytes back */
            b->buf = 0; b->cnt = 0; b->pad = 0;
            at = b->pos;
            if (b->n - b->pos < 4) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + at, "stored block header truncated");
            len = (size_t)b->in[at] | ((size_t)b->in[at + 1] << 8);
            nlen = (size_t)b->in[at + 2] | ((size_t)b->in[at + 3] << 8);
            if ((len ^ 0xFFFF) != nlen) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + at + 1, "stored block length check failed");
            b->pos += 4;
            if (b->n - b->pos < len) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + b->n, "stored block truncated");
            if (cap - o < len) return sio__fail(err, SIO_ERR_CAPACITY, 0, base + b->pos, "inflated data exceeds %lu bytes", (unsigned long)cap);
            memcpy(out + o, b->in + b->pos, len);
            o += len; b->pos += len;
        } else if (type == 1 || type == 2) {
            if (type == 1) {
                int i;
                for (i = 0; i < 144; i++) st->lens[i] = 8;
                for (; i < 256; i++) st->lens[i] = 9;
                for (; i < 280; i++) st->lens[i] = 7;
                for (; i < 288; i++) st->lens[i] = 8;
                sio__huff_build(&st->lit, st->lens, 288);
                for (i = 0; i < 30; i++) st->lens[i] = 5;
                sio__huff_build(&st->dist, st->lens, 30);
            } else {
                static const unsigned char order[19] = {16,17,18,0,8,7,9,6,10,5,11,4,12,3,13,2,14,1,15};
                int nlit = (int)sio__bits_get(b, 5) + 257, ndist = (int)sio__bits_get(b, 5) + 1;
                int ncode = (int)sio__bits_get(b, 4) + 4, i = 0;
                if (nlit > 286 || ndist > 30) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "bad dynamic block code counts");
                memset(st->lens, 0, 19);
                for (i = 0; i < ncode; i++) st->lens[order[i]] = (unsigned char)sio__bits_get(b, 3);
                if (sio__bits_over(b)) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + b->n, "deflate stream truncated");
                if (sio__huff_build(&st->lit, st->lens, 19)) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "bad code-length code");
                i = 0;
                while (i < nlit + ndist) {
                    int s = sio__huff_decode(b, &st->lit), rep = 0; unsigned char val = 0;
                    if (s < 0 || sio__bits_over(b)) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "bad code lengths");
                    if (s < 16) { st->lens[i++] = (unsigned char)s; continue; }
                    if (s == 16) { if (i == 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "repeat with no previous length"); val = st->lens[i - 1]; rep = 3 + (int)sio__bits_get(b, 2); }
                    else if (s == 17) rep = 3 + (int)sio__bits_get(b, 3);
                    else rep = 11 + (int)sio__bits_get(b, 7);
                    if (i + rep > nlit + ndist) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "code lengths overflow");
                    while (rep--) st->lens[i++] = val;
                }
                if (st->lens[256] == 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "no end-of-block code");
                if (sio__huff_build(&st->lit, st->lens, nlit)) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "over-subscribed literal code");
                {
                    unsigned char dl[30];
                    memcpy(dl, st->lens + nlit, (size_t)ndist);
                    if (sio__huff_build(&st->dist, dl, ndist)) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "over-subscribed distance code");
                }
            }
            for (;;) {
                int s = sio__huff_decode(b, &st->lit);
                if (sio__bits_over(b)) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + b->n, "deflate stream truncated");
                if (s < 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "invalid literal/length code");
                if (s < 256) {
                    if (o >= cap) return sio__fail(err, SIO_ERR_CAPACITY, 0, base + b->pos, "inflated data exceeds %lu bytes", (unsigned long)cap);
                    out[o++] = (unsigned char)s;
                } else if (s == 256) {
                    break;
                } else {
                    size_t len, dist; int ds;
                    s -= 257;
                    if (s >= 29) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "invalid length code");
                    len = sio__len_base[s] + sio__bits_get(b, sio__len_extra[s]);
                    ds = sio__huff_decode(b, &st->dist);
                    if (ds < 0 || ds >= 30) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "invalid distance code");
                    dist = sio__dist_base[ds] + sio__bits_get(b, sio__dist_extra[ds]);
                    if (sio__bits_over(b)) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + b->n, "deflate stream truncated");
                    if (dist > o) return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "distance %lu reaches before the start of the output", (unsigned long)dist);
                    if (cap - o < len) return sio__fail(err, SIO_ERR_CAPACITY, 0, base + b->pos, "inflated data exceeds %lu bytes", (unsigned long)cap);
                    {
                        unsigned char *d = out + o; const unsigned char *sp = d - dist; size_t k;
                        if (dist >= len) memcpy(d, sp, len);
                        else if (dist == 1) memset(d, sp[0], len);
                        else for (k = 0; k < len; k++) d[k] = sp[k];   /* overlapping copy repeats the pattern */
                    }
                    o += len;
                }
            }
        } else {
            return sio__fail(err, SIO_ERR_MALFORMED, 0, base + b->pos, "invalid deflate block type 3");
        }
    } while (!final);
    *outn = o;
    return SIO_OK;
}

SHAPE_IO_DEF sio_result sio_inflate(void *out, size_t cap, size_t *out_size, const void *in,
                                    size_t in_size, int wrapper, size_t *in_used, sio_error *err)
{
    const unsigned char *p = (const unsigned char *)in;
    size_t hdr = 0, produced = 0, end;
    sio__bits b; sio__inflate_state st; sio_result r;
    if (!out_size || (!in && in_size) || (!out && cap)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_inflate: NULL argument");
    *out_size = 0;
    if (wrapper == SIO_INFLATE_AUTO) {
        if (in_size >= 2 && p[0] == 0x1f && p[1] == 0x8b) wrapper = SIO_INFLATE_GZIP;
        else if (in_size >= 2 && (p[0] & 15) == 8 && (p[0] >> 4) <= 7 && ((p[0] << 8) | p[1]) % 31 == 0) wrapper = SIO_INFLATE_ZLIB;
        else wrapper = SIO_INFLATE_RAW;
    }
    if (wrapper == SIO_INFLATE_GZIP) {
        int flg;
        if (in_size < 18) return sio__fail(err, SIO_ERR_TRUNCATED, 0, in_size, "gzip stream shorter than its header and trailer");
        if (p[0] != 0x1f || p[1] != 0x8b) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "not a gzip stream");
        if (p[2] != 8) return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 2, "gzip compression method %d is not deflate", p[2]);
        flg = p[3];
        if (flg & 0xE0) return sio__fail(err, SIO_ERR_MALFORMED, 0, 3, "gzip reserved flag bits set");
        hdr = 10;
        if (flg & 4) { /* FEXTRA */
            size_t xlen;
            if (in_size - hdr < 2) return sio__fail(err, SIO_ERR_TRUNCATED, 0, hdr, "gzip extra field truncated");
            xlen = (size_t)p[hdr] | ((size_t)p[hdr + 1] << 8);
            hdr += 2;
            if (in_size - hdr < xlen) return sio__fail(err, SIO_ERR_TRUNCATED, 0, hdr, "gzip extra field truncated");
            hdr += xlen;
        }
        if (flg & 8) { while (hdr < in_size && p[hdr]) hdr++; if (hdr >= in_size) return sio__fail(err, SIO_ERR_TRUNCATED, 0, hdr, "gzip file name unterminated"); hdr++; }
        if (flg & 16) { while (hdr < in_size && p[hdr]) hdr++; if (hdr >= in_size) return sio__fail(err, SIO_ERR_TRUNCATED, 0, hdr, "gzip comment unterminated"); hdr++; }
        if (flg & 2) {
            uint32_t c;
            if (in_size - hdr < 2) return sio__fail(err, SIO_ERR_TRUNCATED, 0, hdr, "gzip header CRC truncated");
            c = sio_crc32(0, p, hdr) & 0xFFFF;
            if (c != ((uint32_t)p[hdr] | ((uint32_t)p[hdr + 1] << 8))) return sio__fail(err, SIO_ERR_CHECKSUM, 0, hdr, "gzip header CRC mismatch");
            hdr += 2;
        }
    } else if (wrapper == SIO_INFLATE_ZLIB) {
        if (in_size < 6) return sio__fail(err, SIO_ERR_TRUNCATED, 0, in_size, "zlib stream too short");
        if ((p[0] & 15) != 8 || (p[0] >> 4) > 7 || ((p[0] << 8) | p[1]) % 31 != 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "bad zlib header");
        if (p[1] & 0x20) return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 1, "zlib preset dictionary not supported");
        hdr = 2;
    } else if (wrapper != SIO_INFLATE_RAW) {
        return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_inflate: bad wrapper %d", wrapper);
    }
    b.in = p + hdr; b.n = in_size - hdr; b.pos = 0; b.buf = 0; b.cnt = 0; b.pad = 0;
    r = sio__inflate_raw(&st, (unsigned char *)out, cap, &produced, &b, hdr, err);
    if (r) return r;
    /* unread whole bytes in the bit buffer go back */
    end = hdr + b.pos - ((size_t)(b.cnt >> 3) - b.pad);
    if (wrapper == SIO_INFLATE_GZIP) {
        uint32_t crc, isz;
        if (in_size - end < 8) return sio__fail(err, SIO_ERR_TRUNCATED, 0, in_size, "gzip trailer truncated");
        crc = (uint32_t)p[end] | ((uint32_t)p[end + 1] << 8) | ((uint32_t)p[end + 2] << 16) | ((uint32_t)p[end + 3] << 24);
        isz = (uint32_t)p[end + 4] | ((uint32_t)p[end + 5] << 8) | ((uint32_t)p[end + 6] << 16) | ((uint32_t)p[end + 7] << 24);
        if (crc != sio_crc32(0, out, produced)) return sio__fail(err, SIO_ERR_CHECKSUM, 0, end, "gzip CRC32 mismatch");
        if (isz != (uint32_t)produced) return sio__fail(err, SIO_ERR_CHECKSUM, 0, end + 4, "gzip ISIZE mismatch");
        end += 8;
    } else if (wrapper == SIO_INFLATE_ZLIB) {
        uint32_t a = 1, bb = 0, want; size_t i; const unsigned char *q = (const unsigned char *)out;
        if (in_size - end < 4) return sio__fail(err, SIO_ERR_TRUNCATED, 0, in_size, "zlib trailer truncated");
        for (i = 0; i < produced; i++) { a += q[i]; if (a >= 65521u) a -= 65521u; bb += a; if (bb >= 65521u) bb -= 65521u; }
        want = ((uint32_t)p[end] << 24) | ((uint32_t)p[end + 1] << 16) | ((uint32_t)p[end + 2] << 8) | (uint32_t)p[end + 3];
        if (want != ((bb << 16) | a)) return sio__fail(err, SIO_ERR_CHECKSUM, 0, end, "zlib Adler-32 mismatch");
        end += 4;
    }
    *out_size = produced;
    if (in_used) *in_used = end;
    return SIO_OK;
}

#ifndef SHAPE_IO_NO_MALLOC
/* ---------------------------------------------------------------- growable buffers */
typedef struct sio__buf { unsigned char *p; size_t n, cap; const sio_allocator *al; } sio__buf;
static void sio__buf_init(sio__buf *b, const sio_allocator *al) { memset(b, 0, sizeof *b); b->al = al; }

/* a (may be NULL, or have alloc NULL) chooses between the user's functions and SHAPE_IO_MALLOC */
static void *sio__alloc(const sio_allocator *a, size_t n)
{
    if (n == 0) n = 1;
    if (a && a->alloc) return a->alloc(n, a->user);
    return SHAPE_IO_MALLOC(n, a ? a->user : NULL);
}
static void sio__dealloc(const sio_allocator *a, void *p)
{
    if (!p) return;
    if (a && a->alloc) { if (a->free) a->free(p, a->user); }
    else SHAPE_IO_FREE(p, a ? a->user : NULL);
}

static int sio__reserve(sio__buf *b, size_t extra)
{
    size_t want, nc; unsigned char *q;
    if (b->cap - b->n >= extra) return 1;
    if (extra > (size_t)-1 / 2 - b->n) return 0;
    want = b->n + extra;
    nc = b->cap ? b->cap : 256;
    while (nc < want) nc *= 2;
    q = (unsigned char *)sio__alloc(b->al, nc);
    if (!q) return 0;
    if (b->n) memcpy(q, b->p, b->n);
    sio__dealloc(b->al, b->p);
    b->p = q; b->cap = nc;
    return 1;
}
static int sio__put(sio__buf *b, const void *d, size_t n)
{
    if (!sio__reserve(b, n)) return 0;
    memcpy(b->p + b->n, d, n); b->n += n;
    return 1;
}
SIO__PRIV SIO__FMT(2, 3) int sio__printf(sio__buf *b, const char *fmt, ...)
{
    char tmp[160]; va_list ap; int k;
    va_start(ap, fmt);
    k = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (k < 0 || (size_t)k >= sizeof tmp) return 0;
    return sio__put(b, tmp, (size_t)k);
}

SHAPE_IO_DEF void sio_free(void *p) { sio__dealloc(NULL, p); }
SHAPE_IO_DEF void sio_free_ex(void *p, const sio_allocator *a) { sio__dealloc(a, p); }
SHAPE_IO_DEF void sio_mesh_free(sio_mesh *m)
{
    sio_allocator al;
    if (!m) return;
    al = m->alloc;
    sio__dealloc(&al, m->v); sio__dealloc(&al, m->t); sio__dealloc(&al, m->scalars);
    memset(m, 0, sizeof *m);
}

/* ---------------------------------------------------------------- mesh builder */
typedef struct sio__mb {
    sio__buf v, t;        /* sio_real xyz, uint32 triples */
    size_t nv, nt;
    sio_real *scalars; char sname[64];
    sio_error *err;
    const sio_allocator *al;
    /* points only (VTK): vertices go to dst (room for dst_cap), cells are checked, not kept */
    int points_only; sio_real *dst; size_t dst_cap;
} sio__mb;

static void sio__mb_free(sio__mb *b) { sio__dealloc(b->al, b->v.p); sio__dealloc(b->al, b->t.p); sio__dealloc(b->al, b->scalars); memset(b, 0, sizeof *b); }

static sio_result sio__mb_vertex(sio__mb *b, double x, double y, double z, size_t line, size_t off)
{
    sio_real q[3];
    if (!(x - x == 0) || !(y - y == 0) || !(z - z == 0))
        return sio__fail(b->err, SIO_ERR_NONFINITE, line, off, "vertex %lu has a non-finite coordinate", (unsigned long)b->nv);
    if (b->nv >= SIO_MAX_ELEMENTS) return sio__fail(b->err, SIO_ERR_LIMIT, line, off, "more than %lu vertices (the reader's limit)", (unsigned long)SIO_MAX_ELEMENTS);
    q[0] = (sio_real)x; q[1] = (sio_real)y; q[2] = (sio_real)z;
    if (!(q[0] - q[0] == 0) || !(q[1] - q[1] == 0) || !(q[2] - q[2] == 0))
        return sio__fail(b->err, SIO_ERR_NONFINITE, line, off, "vertex %lu overflows the real type", (unsigned long)b->nv);
    if (!sio__put(&b->v, q, sizeof q)) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for vertices");
    b->nv++;
    return SIO_OK;
}
/* nvert vertices x[0..3 nvert) with sio__mb_vertex's checks in its order, into room the caller
   made (b->dst, or b->v reserved) */
static sio_result sio__mb_vertices(sio__mb *b, const double *x, size_t nvert, size_t line, size_t off)
{
    size_t i; sio_real *q;
    if (nvert == 0) return SIO_OK;   /* (the room may be a NULL pointer then) */
    q = b->points_only ? b->dst + 3 * b->nv : (sio_real *)(void *)(b->v.p + b->v.n);
    for (i = 0; i < nvert; i++, x += 3, q += 3) {
        if (!(x[0] - x[0] == 0) || !(x[1] - x[1] == 0) || !(x[2] - x[2] == 0))
            return sio__fail(b->err, SIO_ERR_NONFINITE, line, off, "vertex %lu has a non-finite coordinate", (unsigned long)b->nv);
        if (b->nv >= SIO_MAX_ELEMENTS) return sio__fail(b->err, SIO_ERR_LIMIT, line, off, "more than %lu vertices (the reader's limit)", (unsigned long)SIO_MAX_ELEMENTS);
        q[0] = (sio_real)x[0]; q[1] = (sio_real)x[1]; q[2] = (sio_real)x[2];
        if (!(q[0] - q[0] == 0) || !(q[1] - q[1] == 0) || !(q[2] - q[2] == 0))
            return sio__fail(b->err, SIO_ERR_NONFINITE, line, off, "vertex %lu overflows the real type", (unsigned long)b->nv);
        b->nv++;
        if (!b->points_only) b->v.n += 3 * sizeof(sio_real);
    }
    return SIO_OK;
}
/* Fan-triangulate polygon idx[0..n) (0-based, already range-checked); n < 3 is dropped. */
static sio_result sio__mb_poly(sio__mb *b, const uint32_t *idx, size_t n)
{
    size_t i;
    if (n < 3) return SIO_OK;
    if (b->nt + (n - 2) > SIO_MAX_ELEMENTS) return sio__fail(b->err, SIO_ERR_LIMIT, 0, 0, "more than %lu triangles (the reader's limit)", (unsigned long)SIO_MAX_ELEMENTS);
    if (b->points_only) { b->nt += n - 2; return SIO_OK; }   /* indices were checked by the caller */
    if (!sio__reserve(&b->t, (n - 2) * 3 * sizeof(uint32_t))) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for triangles");
    for (i = 1; i + 1 < n; i++) {
        uint32_t tri[3]; tri[0] = idx[0]; tri[1] = idx[i]; tri[2] = idx[i + 1];
        memcpy(b->t.p + b->t.n, tri, sizeof tri); b->t.n += sizeof tri; b->nt++;
    }
    return SIO_OK;
}
static sio_result sio__mb_tri(sio__mb *b, uint32_t a, uint32_t c, uint32_t d)
{
    uint32_t t[3]; t[0] = a; t[1] = c; t[2] = d;
    return sio__mb_poly(b, t, 3);
}
/* Hand the arrays to m (shrinking nothing: the capacity slack is at most 2x). */
static sio_result sio__mb_finish(sio__mb *b, sio_mesh *m)
{
    size_t i;
    for (i = 0; i < 3 * b->nt; i++) {
        uint32_t k; memcpy(&k, b->t.p + i * 4, 4);
        if (k >= b->nv) { sio_result r = sio__fail(b->err, SIO_ERR_RANGE, 0, 0, "triangle %lu uses vertex %lu but there are %lu vertices", (unsigned long)(i / 3), (unsigned long)k, (unsigned long)b->nv); sio__mb_free(b); return r; }
    }
    memset(m, 0, sizeof *m);
    if (b->al) m->alloc = *b->al;
    m->nv = b->nv; m->nt = b->nt;
    if (b->nv) m->v = (sio_real *)(void *)b->v.p; else sio__dealloc(b->al, b->v.p);
    if (b->nt) m->t = (uint32_t *)(void *)b->t.p; else sio__dealloc(b->al, b->t.p);
    m->scalars = b->scalars;
    memcpy(m->scalars_name, b->sname, sizeof m->scalars_name);
    memset(b, 0, sizeof *b);
    return SIO_OK;
}

/* ---------------------------------------------------------------- text scanning */
typedef struct sio__rd { const unsigned char *s; size_t n, pos, line; sio_error *err; int bin; const sio_allocator *al; } sio__rd;
#define SIO__LN(r) ((r)->bin ? (size_t)0 : (r)->line)

static int sio__isspace(int c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }
/* skip whitespace (and newlines, counting them) */
static void sio__skip_ws(sio__rd *r)
{
    while (r->pos < r->n && sio__isspace(r->s[r->pos])) { if (r->s[r->pos] == '\n') r->line++; r->pos++; }
}
/* skip blanks within the line only */
static void sio__skip_blank(sio__rd *r)
{
    while (r->pos < r->n && (r->s[r->pos] == ' ' || r->s[r->pos] == '\t' || r->s[r->pos] == '\r' || r->s[r->pos] == '\f' || r->s[r->pos] == '\v')) r->pos++;
}
/* the token starting at r->pos (after the caller skipped what it skips); returns its length */
static size_t sio__tok_here(sio__rd *r, const char **t)
{
    size_t st = r->pos;
    while (r->pos < r->n && !sio__isspace(r->s[r->pos])) r->pos++;
    *t = (const char *)r->s + st;
    return r->pos - st;
}
/* next whitespace-delimited token; returns its length (0 at end) */
static size_t sio__tok(sio__rd *r, const char **t) { sio__skip_ws(r); return sio__tok_here(r, t); }
/* token within the current line only */
static size_t sio__tok_line(sio__rd *r, const char **t) { sio__skip_blank(r); return sio__tok_here(r, t); }
/* move past the end of the current line */
static void sio__next_line(sio__rd *r)
{
    while (r->pos < r->n && r->s[r->pos] != '\n') r->pos++;
    if (r->pos < r->n) { r->pos++; r->line++; }
}

static int sio__parse_double(const char *t, size_t n, double *out)
{
    char buf[80]; char *e; size_t i;
    if (n == 0 || n >= sizeof buf) return 0;
    for (i = 0; i < n; i++) {   /* only characters of a C number (strtod would also take hex) */
        char c = t[i];
        if (!((c >= '0' && c <= '9') || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E' ||
              c == 'n' || c == 'N' || c == 'a' || c == 'A' || c == 'i' || c == 'I' || c == 'f' || c == 'F' ||
              c == 't' || c == 'T' || c == 'y' || c == 'Y')) return 0;
    }
    memcpy(buf, t, n); buf[n] = 0;
    *out = strtod(buf, &e);
    return e == buf + n;
}
static int sio__parse_int(const char *t, size_t n, long long *out)
{
    size_t i = 0; int neg = 0; unsigned long long v = 0;
    if (n == 0) return 0;
    if (t[0] == '-' || t[0] == '+') { neg = t[0] == '-'; i = 1; }
    if (i == n) return 0;
    for (; i < n; i++) {
        if (t[i] < '0' || t[i] > '9') return 0;
        v = v * 10 + (unsigned)(t[i] - '0');
        if (v > (1ull << 62)) return 0;
    }
    *out = neg ? -(long long)v : (long long)v;
    return 1;
}
/* line for "file ends" messages: the last line that has content */
static size_t sio__eof_line(const sio__rd *r)
{
    size_t l = r->line, i = r->n;
    if (r->bin) return 0;
    while (i > 0 && sio__isspace(r->s[i - 1])) { if (r->s[i - 1] == '\n' && l > 1) l--; i--; }
    return l;
}
static sio_result sio__rd_double(sio__rd *r, double *x, const char *what)
{
    const char *t; size_t n = sio__tok(r, &t);
    if (n == 0) return sio__fail(r->err, SIO_ERR_TRUNCATED, sio__eof_line(r), r->pos, "file ends where %s was expected", what);
    if (!sio__parse_double(t, n, x)) return sio__fail(r->err, SIO_ERR_MALFORMED, SIO__LN(r), r->pos, "bad number '%.*s' for %s", (int)(n > 40 ? 40 : n), t, what);
    return SIO_OK;
}
static sio_result sio__rd_int(sio__rd *r, long long *x, const char *what)
{
    const char *t; size_t n = sio__tok(r, &t);
    if (n == 0) return sio__fail(r->err, SIO_ERR_TRUNCATED, sio__eof_line(r), r->pos, "file ends where %s was expected", what);
    if (!sio__parse_int(t, n, x)) return sio__fail(r->err, SIO_ERR_MALFORMED, SIO__LN(r), r->pos, "bad integer '%.*s' for %s", (int)(n > 40 ? 40 : n), t, what);
    return SIO_OK;
}
/* a count from a header: non-negative, within SIO_MAX_ELEMENTS and plausible for the bytes left
   (each item needs at least min_bytes) */
static sio_result sio__check_count(sio_error *err, long long c, size_t min_bytes, size_t left, size_t line, size_t off, const char *what)
{
    if (c < 0) return sio__fail(err, SIO_ERR_MALFORMED, line, off, "negative %s count %lld", what, c);
    if ((unsigned long long)c > (unsigned long long)SIO_MAX_ELEMENTS) return sio__fail(err, SIO_ERR_LIMIT, line, off, "%s count %lld exceeds the reader's limit of %lu", what, c, (unsigned long)SIO_MAX_ELEMENTS);
    if (min_bytes && (size_t)c > left / min_bytes) return sio__fail(err, SIO_ERR_TRUNCATED, line, off, "%s count %lld needs more than the %lu bytes left", what, c, (unsigned long)left);
    return SIO_OK;
}

/* ---------------------------------------------------------------- binary scalar types */
enum { SIO__I8, SIO__U8, SIO__I16, SIO__U16, SIO__I32, SIO__U32, SIO__I64, SIO__U64, SIO__F32, SIO__F64, SIO__NTYPES };
static const unsigned char sio__tsize[SIO__NTYPES] = {1, 1, 2, 2, 4, 4, 8, 8, 4, 8};

/* read one value of type ty at p (big-endian if be) as double */
static double sio__get(const unsigned char *p, int ty, int be)
{
    unsigned char q[8] = {0, 0, 0, 0, 0, 0, 0, 0}; int k = sio__tsize[ty], i;
    for (i = 0; i < k; i++) q[i] = be ? p[k - 1 - i] : p[i];   /* q little-endian */
    switch (ty) {
    case SIO__I8: return (double)(signed char)q[0];
    case SIO__U8: return (double)q[0];
    case SIO__I16: return (double)(int16_t)(uint16_t)(q[0] | (q[1] << 8));
    case SIO__U16: return (double)(uint16_t)(q[0] | (q[1] << 8));
    case SIO__I32: case SIO__U32: case SIO__F32: {
        uint32_t u = (uint32_t)q[0] | ((uint32_t)q[1] << 8) | ((uint32_t)q[2] << 16) | ((uint32_t)q[3] << 24);
        if (ty == SIO__I32) return (double)(int32_t)u;
        if (ty == SIO__U32) return (double)u;
        { float f; memcpy(&f, &u, 4); return (double)f; }
    }
    default: {
        uint64_t u = 0;
        for (i = 7; i >= 0; i--) u = (u << 8) | q[i];
        if (ty == SIO__I64) return (double)(int64_t)u;
        if (ty == SIO__U64) return (double)u;
        { double d; memcpy(&d, &u, 8); return d; }
    }
    }
}
/* count values of type ty from p (big-endian if be) into out: sio__get's results, the type and
   byte order chosen once per call, not per value */
static void sio__get_n(double *out, const unsigned char *p, int ty, int be, size_t count)
{
    size_t i;
    if (ty == SIO__F64 || ty == SIO__I64 || ty == SIO__U64) {
        for (i = 0; i < count; i++, p += 8) {
            uint64_t u; double d;
            if (be) u = ((uint64_t)p[0] << 56) | ((uint64_t)p[1] << 48) | ((uint64_t)p[2] << 40) | ((uint64_t)p[3] << 32) |
                        ((uint64_t)p[4] << 24) | ((uint64_t)p[5] << 16) | ((uint64_t)p[6] << 8) | (uint64_t)p[7];
            else u = ((uint64_t)p[7] << 56) | ((uint64_t)p[6] << 48) | ((uint64_t)p[5] << 40) | ((uint64_t)p[4] << 32) |
                     ((uint64_t)p[3] << 24) | ((uint64_t)p[2] << 16) | ((uint64_t)p[1] << 8) | (uint64_t)p[0];
            if (ty == SIO__F64) { memcpy(&d, &u, 8); out[i] = d; }
            else out[i] = ty == SIO__I64 ? (double)(int64_t)u : (double)u;
        }
    } else if (ty == SIO__F32 || ty == SIO__I32 || ty == SIO__U32) {
        for (i = 0; i < count; i++, p += 4) {
            uint32_t u; float f;
            if (be) u = ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | (uint32_t)p[3];
            else u = ((uint32_t)p[3] << 24) | ((uint32_t)p[2] << 16) | ((uint32_t)p[1] << 8) | (uint32_t)p[0];
            if (ty == SIO__F32) { memcpy(&f, &u, 4); out[i] = (double)f; }
            else out[i] = ty == SIO__I32 ? (double)(int32_t)u : (double)u;
        }
    } else {
        size_t sz = sio__tsize[ty];
        for (i = 0; i < count; i++) out[i] = sio__get(p + i * sz, ty, be);
    }
}
static void sio__put_u32(unsigned char *p, uint32_t u, int be)
{
    int i; for (i = 0; i < 4; i++) p[be ? 3 - i : i] = (unsigned char)(u >> (8 * i));
}
static void sio__put_f32(unsigned char *p, float f, int be) { uint32_t u; memcpy(&u, &f, 4); sio__put_u32(p, u, be); }
static void sio__put_f64(unsigned char *p, double d, int be)
{
    uint64_t u; int i; memcpy(&u, &d, 8);
    for (i = 0; i < 8; i++) p[be ? 7 - i : i] = (unsigned char)(u >> (8 * i));
}
/* integral value usable as a vertex index in [0, nv)? */
static int sio__index_ok(double x, size_t nv) { return x >= 0 && x < (double)nv && x == floor(x); }

/* ---------------------------------------------------------------- VTK legacy */
static int sio__vtk_type(const char *t, size_t n)
{
    if (sio__ieq(t, n, "unsigned_char")) return SIO__U8;
    if (sio__ieq(t, n, "char") || sio__ieq(t, n, "signed_char")) return SIO__I8;
    if (sio__ieq(t, n, "unsigned_short")) return SIO__U16;
    if (sio__ieq(t, n, "short")) return SIO__I16;
    if (sio__ieq(t, n, "unsigned_int")) return SIO__U32;
    if (sio__ieq(t, n, "int") || sio__ieq(t, n, "vtkIdType") || sio__ieq(t, n, "vtktypeint32")) return SIO__I32;
    if (sio__ieq(t, n, "vtktypeuint32")) return SIO__U32;
    if (sio__ieq(t, n, "unsigned_long") || sio__ieq(t, n, "vtktypeuint64")) return SIO__U64;
    if (sio__ieq(t, n, "long") || sio__ieq(t, n, "vtktypeint64")) return SIO__I64;
    if (sio__ieq(t, n, "float")) return SIO__F32;
    if (sio__ieq(t, n, "double")) return SIO__F64;
    return -1;
}
static sio_result sio__vtk_rtype(sio__rd *r, int *ty)
{
    const char *t; size_t n = sio__tok_line(r, &t);
    if (n == 0) return sio__fail(r->err, SIO_ERR_MALFORMED, SIO__LN(r), r->pos, "missing data type");
    *ty = sio__vtk_type(t, n);
    if (*ty < 0) return sio__fail(r->err, SIO_ERR_UNSUPPORTED, SIO__LN(r), r->pos, "unsupported data type '%.*s'", (int)(n > 40 ? 40 : n), t);
    return SIO_OK;
}
/* read (out != NULL) or skip count values of type ty; binary data starts on the next line */
static sio_result sio__vtk_values(sio__rd *r, int ty, size_t count, double **out, const char *what)
{
    size_t i;
    if (out) *out = NULL;
    if (r->bin) {
        size_t sz = sio__tsize[ty];
        sio__next_line(r);
        if (count > (r->n - r->pos) / sz)
            return sio__fail(r->err, SIO_ERR_TRUNCATED, 0, r->pos, "%s: %lu values of %lu bytes do not fit in the %lu bytes left", what, (unsigned long)count, (unsigned long)sz, (unsigned long)(r->n - r->pos));
        if (out) {
            double *d = (double *)sio__alloc(r->al, count * sizeof(double));
            if (!d) return sio__fail(r->err, SIO_ERR_NOMEM, 0, 0, "out of memory for %s", what);
            sio__get_n(d, r->s + r->pos, ty, 1, count);
            *out = d;
        }
        r->pos += count * sz;
        return SIO_OK;
    } else {
        double *d = NULL; sio_result e;
        if (count > (r->n - r->pos) / 2 + 1)
            return sio__fail(r->err, SIO_ERR_TRUNCATED, r->line, 0, "%s: %lu values cannot fit in the %lu bytes left", what, (unsigned long)count, (unsigned long)(r->n - r->pos));
        if (out) {
            d = (double *)sio__alloc(r->al, count * sizeof(double));
            if (!d) return sio__fail(r->err, SIO_ERR_NOMEM, 0, 0, "out of memory for %s", what);
        }
        for (i = 0; i < count; i++) {
            double x;
            if ((e = sio__rd_double(r, &x, what)) != SIO_OK) { sio__dealloc(r->al, d); return e; }
            if (d) d[i] = x;
        }
        if (out) *out = d;
        return SIO_OK;
    }
}
static int sio__vtk_is_keyword(const char *t, size_t n)
{
    static const char *const kw[] = {"POINTS", "VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS", "POINT_DATA",
        "CELL_DATA", "SCALARS", "COLOR_SCALARS", "LOOKUP_TABLE", "VECTORS", "NORMALS", "TEXTURE_COORDINATES",
        "TENSORS", "TENSORS6", "FIELD", "GLOBAL_IDS", "PEDIGREE_IDS", "METADATA", NULL};
    int i;
    for (i = 0; kw[i]; i++) if (sio__ieq(t, n, kw[i])) return 1;
    return 0;
}

/* kind: 0 vertices/lines (checked, ignored), 1 polygons, 2 strips */
static sio_result sio__vtk_cell(sio__mb *b, sio__rd *r, int kind, const double *c, size_t cnt, size_t at)
{
    size_t j; sio_result e;
    for (j = 0; j < cnt; j++)
        if (!sio__index_ok(c[j], b->nv))
            return sio__fail(r->err, SIO_ERR_RANGE, SIO__LN(r), at, "cell index %.17g out of range (%lu points)", c[j], (unsigned long)b->nv);
    if (kind == 1) {
        for (j = 1; j + 1 < cnt; j++)
            if ((e = sio__mb_tri(b, (uint32_t)c[0], (uint32_t)c[j], (uint32_t)c[j + 1])) != SIO_OK) return e;
    } else if (kind == 2) {
        for (j = 0; j + 2 < cnt; j++) {   /* strip: every other triangle flips to keep the orientation */
            if (j & 1) e = sio__mb_tri(b, (uint32_t)c[j + 1], (uint32_t)c[j], (uint32_t)c[j + 2]);
            else e = sio__mb_tri(b, (uint32_t)c[j], (uint32_t)c[j + 1], (uint32_t)c[j + 2]);
            if (e) return e;
        }
    }
    return SIO_OK;
}

/* sio__read_vtk in named steps: the header, then one step per section keyword. */
typedef struct sio__vtk {
    sio__mb *b; sio__rd *r; size_t n;
    int have_points;
    int attr_mode;           /* 0 none yet, 1 POINT_DATA, 2 CELL_DATA */
    size_t attr_count;       /* tuples in the current attribute block */
} sio__vtk;

/* "# vtk DataFile Version", title, ASCII | BINARY, DATASET POLYDATA */
static sio_result sio__vtk_header(sio__vtk *v)
{
    sio__mb *b = v->b; sio__rd *r = v->r; const char *t; size_t k;
    if (v->n < 5 || memcmp(r->s, "# vtk", 5) != 0) return sio__fail(b->err, SIO_ERR_MALFORMED, 1, 0, "missing '# vtk DataFile Version' header");
    sio__next_line(r);                         /* version line */
    if (r->pos >= v->n) return sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "file ends before the title line");
    sio__next_line(r);                         /* title line */
    k = sio__tok(r, &t);
    if (k == 0) return sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "file ends before ASCII/BINARY");
    if (sio__ieq(t, k, "BINARY")) r->bin = 1;
    else if (!sio__ieq(t, k, "ASCII")) return sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "expected ASCII or BINARY, found '%.*s'", (int)(k > 40 ? 40 : k), t);
    k = sio__tok(r, &t);
    if (k == 0) return sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "file ends before DATASET");
    if (!sio__ieq(t, k, "DATASET")) return sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "expected DATASET, found '%.*s'", (int)(k > 40 ? 40 : k), t);
    k = sio__tok(r, &t);
    if (!sio__ieq(t, k, "POLYDATA")) return sio__fail(b->err, k ? SIO_ERR_UNSUPPORTED : SIO_ERR_TRUNCATED, r->line, 0, "only DATASET POLYDATA is supported, found '%.*s'", (int)(k > 40 ? 40 : k), t);
    return SIO_OK;
}

/* POINTS n type, then 3n values */
static sio_result sio__vtk_points(sio__vtk *v, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; long long a; int ty; size_t i; sio_result e;
    double *vals = NULL;
    if (v->have_points) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "second POINTS section");
    if ((e = sio__rd_int(r, &a, "the point count")) || (e = sio__vtk_rtype(r, &ty))) return e;
    if ((e = sio__check_count(b->err, a, r->bin ? 3u * sio__tsize[ty] : 6u, v->n - r->pos + 1, kwline, kwpos, "point"))) return e;
    if (b->points_only) {
        if ((size_t)a > b->dst_cap) { b->nv = (size_t)a; return sio__fail(b->err, SIO_ERR_CAPACITY, kwline, kwpos, "%lld points, room for %lu", a, (unsigned long)b->dst_cap); }
    } else if (!sio__reserve(&b->v, (size_t)a * 3 * sizeof(sio_real))) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for points");
    if (r->bin) {   /* decoded in blocks on the stack: no parse error is possible past the size check */
        double blk[3 * 128];
        size_t sz = sio__tsize[ty], cnt = (size_t)a * 3, k;
        sio__next_line(r);
        if (cnt > (r->n - r->pos) / sz)
            return sio__fail(r->err, SIO_ERR_TRUNCATED, 0, r->pos, "%s: %lu values of %lu bytes do not fit in the %lu bytes left", "POINTS", (unsigned long)cnt, (unsigned long)sz, (unsigned long)(r->n - r->pos));
        for (i = 0; i < (size_t)a && !e; i += k) {
            k = (size_t)a - i < 128 ? (size_t)a - i : 128;
            sio__get_n(blk, r->s + r->pos + 3 * i * sz, ty, 1, 3 * k);
            e = sio__mb_vertices(b, blk, k, kwline, kwpos);
        }
        r->pos += cnt * sz;
    } else {
        if ((e = sio__vtk_values(r, ty, (size_t)a * 3, &vals, "POINTS"))) return e;
        e = sio__mb_vertices(b, vals, (size_t)a, kwline, kwpos);
        sio__dealloc(b->al, vals);
    }
    if (!e) v->have_points = 1;
    return e;
}

/* VTK >= 5.1 cells: OFFSETS type + a values, CONNECTIVITY type + c2 values */
static sio_result sio__vtk_cells_offsets(sio__vtk *v, int kind, long long a, long long c2, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; const char *t; size_t k, i, nconn, o0 = 0; int ty; sio_result e;
    double *vals = NULL, *offs = NULL;
    if ((e = sio__vtk_rtype(r, &ty))) return e;
    if ((e = sio__check_count(b->err, a, r->bin ? sio__tsize[ty] : 2u, v->n - r->pos + 1, kwline, kwpos, "offset"))) return e;
    if ((e = sio__check_count(b->err, c2, r->bin ? sio__tsize[ty] : 2u, v->n - r->pos + 1, kwline, kwpos, "connectivity"))) return e;
    if ((e = sio__vtk_values(r, ty, (size_t)a, &offs, "OFFSETS"))) return e;
    k = sio__tok(r, &t);
    if (!k || !sio__ieq(t, k, "CONNECTIVITY")) e = sio__fail(b->err, k ? SIO_ERR_MALFORMED : SIO_ERR_TRUNCATED, SIO__LN(r), r->pos, "expected CONNECTIVITY after OFFSETS");
    if (!e) e = sio__vtk_rtype(r, &ty);
    if (!e) e = sio__vtk_values(r, ty, (size_t)c2, &vals, "CONNECTIVITY");
    nconn = (size_t)c2;
    if (!e && a == 0 && nconn) e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "connectivity without offsets");
    if (!e && a > 0 && (offs[0] != 0 || offs[a - 1] != (double)nconn)) e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "OFFSETS must start at 0 and end at the connectivity size");
    for (i = 0; !e && i + 1 < (size_t)a; i++) {
        double x0 = offs[i], x1 = offs[i + 1];
        if (!(x1 >= x0) || x1 > (double)nconn || x1 != floor(x1)) { e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "OFFSETS not increasing at cell %lu", (unsigned long)i); break; }
        o0 = (size_t)x0;
        e = sio__vtk_cell(b, r, kind, vals + o0, (size_t)x1 - o0, kwpos);
    }
    sio__dealloc(b->al, vals); sio__dealloc(b->al, offs);
    return e;
}

/* Points only, binary legacy cells: the checks of sio__vtk_values + sio__vtk_cell + sio__mb_poly
   below, in their order and with their messages, straight from the big-endian int32 entries
   (nothing allocated, no triangle kept). */
static uint32_t sio__be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | (uint32_t)p[3];
}
static sio_result sio__vtk_cells_check(sio__vtk *v, int kind, size_t ncell, size_t nconn, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; size_t i, j, k; const unsigned char *p;
    sio__next_line(r);
    if (nconn > (r->n - r->pos) / 4)
        return sio__fail(r->err, SIO_ERR_TRUNCATED, 0, r->pos, "%s: %lu values of %lu bytes do not fit in the %lu bytes left", "cells", (unsigned long)nconn, 4ul, (unsigned long)(r->n - r->pos));
    p = r->s + r->pos;
    r->pos += nconn * 4;
    for (i = 0, k = 0; i < ncell; i++) {
        int32_t cnt; size_t c, ntri;
        if (k >= nconn) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cell %lu starts past the %lu entries", (unsigned long)i, (unsigned long)nconn);
        cnt = (int32_t)sio__be32(p + 4 * k);
        if (cnt < 0 || (size_t)cnt > nconn - k - 1) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cell %lu: bad size %.17g", (unsigned long)i, (double)cnt);
        c = (size_t)cnt;
        for (j = 0; j < c; j++) {
            int32_t x = (int32_t)sio__be32(p + 4 * (k + 1 + j));
            if (x < 0 || (size_t)x >= b->nv)
                return sio__fail(r->err, SIO_ERR_RANGE, SIO__LN(r), kwpos, "cell index %.17g out of range (%lu points)", (double)x, (unsigned long)b->nv);
        }
        ntri = (kind == 1 || kind == 2) && c >= 3 ? c - 2 : 0;
        if (ntri && b->nt + ntri > SIO_MAX_ELEMENTS) return sio__fail(b->err, SIO_ERR_LIMIT, 0, 0, "more than %lu triangles (the reader's limit)", (unsigned long)SIO_MAX_ELEMENTS);
        b->nt += ntri;
        k += c + 1;
    }
    if (k != nconn) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cells use %lu entries, header says %lu", (unsigned long)k, (unsigned long)nconn);
    return SIO_OK;
}

/* legacy cells: c2 entries, each cell its size then its indices */
static sio_result sio__vtk_cells_legacy(sio__vtk *v, int kind, long long a, long long c2, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; size_t i, k, ncell, nconn; sio_result e;
    double *vals = NULL;
    if ((e = sio__check_count(b->err, c2, r->bin ? 4u : 2u, v->n - r->pos + 1, kwline, kwpos, "cell entries"))) return e;
    if ((e = sio__check_count(b->err, a, 0, 0, kwline, kwpos, "cell"))) return e;
    ncell = (size_t)a; nconn = (size_t)c2;
    if (ncell > nconn) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "%lu cells cannot fit in %lu entries", (unsigned long)ncell, (unsigned long)nconn);
    if (r->bin && b->points_only) return sio__vtk_cells_check(v, kind, ncell, nconn, kwline, kwpos);
    if ((e = sio__vtk_values(r, SIO__I32, nconn, &vals, "cells"))) return e;
    for (i = 0, k = 0; i < ncell && !e; i++) {
        double cnt;
        if (k >= nconn) { e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cell %lu starts past the %lu entries", (unsigned long)i, (unsigned long)nconn); break; }
        cnt = vals[k];
        if (!(cnt >= 0) || cnt != floor(cnt) || cnt > (double)(nconn - k - 1)) { e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cell %lu: bad size %.17g", (unsigned long)i, cnt); break; }
        e = sio__vtk_cell(b, r, kind, vals + k + 1, (size_t)cnt, kwpos);
        k += (size_t)cnt + 1;
    }
    if (!e && k != nconn) e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cells use %lu entries, header says %lu", (unsigned long)k, (unsigned long)nconn);
    sio__dealloc(b->al, vals);
    return e;
}

/* POLYGONS / TRIANGLE_STRIPS / LINES / VERTICES n size, in either layout */
static sio_result sio__vtk_cells(sio__vtk *v, int kind, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; const char *t; size_t k, save_pos, save_line; long long a, c2; sio_result e;
    if (!v->have_points) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "cells before POINTS");
    if ((e = sio__rd_int(r, &a, "the cell count")) || (e = sio__rd_int(r, &c2, "the cell size"))) return e;
    save_pos = r->pos; save_line = r->line;
    k = sio__tok(r, &t);
    if (k && sio__ieq(t, k, "OFFSETS")) return sio__vtk_cells_offsets(v, kind, a, c2, kwline, kwpos);
    r->pos = save_pos; r->line = save_line;
    return sio__vtk_cells_legacy(v, kind, a, c2, kwline, kwpos);
}

/* FIELD name n, then n arrays "name components tuples type values" (all skipped) */
static sio_result sio__vtk_field(sio__vtk *v, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; const char *nm; size_t nml; long long na, i2; int ty; sio_result e;
    nml = sio__tok_line(r, &nm);
    if ((e = sio__rd_int(r, &na, "the FIELD array count"))) return e;
    if ((e = sio__check_count(b->err, na, 4u, v->n - r->pos + 1, kwline, kwpos, "FIELD array"))) return e;
    for (i2 = 0; i2 < na && !e; i2++) {
        long long nc, nt2;
        nml = sio__tok(r, &nm);
        if (!nml) return sio__fail(b->err, SIO_ERR_TRUNCATED, SIO__LN(r), r->pos, "file ends inside FIELD");
        if (sio__ieq(nm, nml, "NULL_ARRAY")) continue;
        if ((e = sio__rd_int(r, &nc, "the component count")) || (e = sio__rd_int(r, &nt2, "the tuple count")) || (e = sio__vtk_rtype(r, &ty))) return e;
        if ((e = sio__check_count(b->err, nc, 0, 0, kwline, kwpos, "component")) || (e = sio__check_count(b->err, nt2, 0, 0, kwline, kwpos, "tuple"))) return e;
        if (nc && (size_t)nt2 > SIO_MAX_ELEMENTS / (size_t)nc) return sio__fail(b->err, SIO_ERR_LIMIT, kwline, kwpos, "FIELD array too large");
        e = sio__vtk_values(r, ty, (size_t)nc * (size_t)nt2, NULL, "FIELD array");
        /* VTK 9 may follow an array with METADATA: handled by the main loop */
    }
    return e;
}

/* SCALARS, COLOR_SCALARS, VECTORS, NORMALS, TEXTURE_COORDINATES, TENSORS(6), LOOKUP_TABLE,
   GLOBAL_IDS, PEDIGREE_IDS: the first 1-component POINT_DATA SCALARS is kept, the rest skipped */
static sio_result sio__vtk_attribute(sio__vtk *v, const char *t, size_t k, size_t kwline, size_t kwpos)
{
    sio__mb *b = v->b; sio__rd *r = v->r; long long a; int ty = SIO__F32; sio_result e;
    size_t mult = 1, cnt; int want = 0; const char *nm = NULL; size_t nml = 0;
    double *vals = NULL;
    if (!v->attr_mode) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "attribute '%.*s' before POINT_DATA or CELL_DATA", (int)k, t);
    if (sio__ieq(t, k, "LOOKUP_TABLE")) {
        nml = sio__tok_line(r, &nm);
        if ((e = sio__rd_int(r, &a, "the lookup table size"))) return e;
        if ((e = sio__check_count(b->err, a, r->bin ? 4u : 8u, v->n - r->pos + 1, kwline, kwpos, "lookup table"))) return e;
        return sio__vtk_values(r, r->bin ? SIO__U8 : SIO__F32, (size_t)a * 4, NULL, "LOOKUP_TABLE");
    }
    nml = sio__tok_line(r, &nm);
    if (!nml) return sio__fail(b->err, SIO_ERR_TRUNCATED, SIO__LN(r), r->pos, "attribute without a name");
    cnt = v->attr_count;
    if (sio__ieq(t, k, "SCALARS")) {
        const char *t2; size_t k2; long long nc = 1;
        if ((e = sio__vtk_rtype(r, &ty))) return e;
        k2 = sio__tok_line(r, &t2);
        if (k2 && (!sio__parse_int(t2, k2, &nc) || nc < 1 || nc > 4)) return sio__fail(b->err, SIO_ERR_MALFORMED, SIO__LN(r), r->pos, "bad SCALARS component count");
        mult = (size_t)nc;
        { /* optional LOOKUP_TABLE line */
            size_t sp = r->pos, sl = r->line;
            k2 = sio__tok(r, &t2);
            if (k2 && sio__ieq(t2, k2, "LOOKUP_TABLE")) { sio__tok_line(r, &t2); }
            else { r->pos = sp; r->line = sl; }
        }
        want = v->attr_mode == 1 && mult == 1 && !b->scalars && !b->points_only;
    } else if (sio__ieq(t, k, "COLOR_SCALARS")) {
        if ((e = sio__rd_int(r, &a, "the color component count"))) return e;
        if (a < 1 || a > 4) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "bad COLOR_SCALARS component count");
        mult = (size_t)a; ty = r->bin ? SIO__U8 : SIO__F32;
    } else if (sio__ieq(t, k, "VECTORS") || sio__ieq(t, k, "NORMALS")) {
        if ((e = sio__vtk_rtype(r, &ty))) return e;
        mult = 3;
    } else if (sio__ieq(t, k, "TEXTURE_COORDINATES")) {
        if ((e = sio__rd_int(r, &a, "the texture dimension"))) return e;
        if (a < 1 || a > 3) return sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "bad texture dimension");
        if ((e = sio__vtk_rtype(r, &ty))) return e;
        mult = (size_t)a;
    } else if (sio__ieq(t, k, "TENSORS") || sio__ieq(t, k, "TENSORS6")) {
        if ((e = sio__vtk_rtype(r, &ty))) return e;
        mult = sio__ieq(t, k, "TENSORS") ? 9 : 6;
    } else { /* GLOBAL_IDS, PEDIGREE_IDS */
        if ((e = sio__vtk_rtype(r, &ty))) return e;
    }
    if ((e = sio__check_count(b->err, (long long)cnt, (r->bin ? sio__tsize[ty] : 2u) * mult, v->n - r->pos + 1, kwline, kwpos, "attribute value"))) return e;
    if ((e = sio__vtk_values(r, ty, cnt * mult, want ? &vals : NULL, "attribute"))) return e;
    if (want) {
        size_t i;
        b->scalars = (sio_real *)sio__alloc(b->al, cnt * sizeof(sio_real) + 1);
        if (!b->scalars) { sio__dealloc(b->al, vals); return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for scalars"); }
        for (i = 0; i < cnt; i++) b->scalars[i] = (sio_real)vals[i];
        memset(b->sname, 0, sizeof b->sname);
        memcpy(b->sname, nm, nml < sizeof b->sname - 1 ? nml : sizeof b->sname - 1);
        sio__dealloc(b->al, vals);
    }
    return SIO_OK;
}

static sio_result sio__read_vtk(sio__mb *b, const unsigned char *s, size_t n)
{
    sio__rd rr, *r = &rr; const char *t; size_t k; sio_result e;
    sio__vtk v;
    int kind;
    rr.s = s; rr.n = n; rr.pos = 0; rr.line = 1; rr.err = b->err; rr.bin = 0; rr.al = b->al;
    memset(&v, 0, sizeof v);
    v.b = b; v.r = r; v.n = n;
    if ((e = sio__vtk_header(&v))) return e;
    for (;;) {
        size_t kwline, kwpos;
        k = sio__tok(r, &t);
        if (k == 0) break;
        kwline = SIO__LN(r); kwpos = r->pos - k;
        if (sio__ieq(t, k, "POINTS")) e = sio__vtk_points(&v, kwline, kwpos);
        else if ((kind = sio__ieq(t, k, "POLYGONS") ? 1 : sio__ieq(t, k, "TRIANGLE_STRIPS") ? 2 :
                         (sio__ieq(t, k, "LINES") || sio__ieq(t, k, "VERTICES")) ? 0 : -1) >= 0)
            e = sio__vtk_cells(&v, kind, kwline, kwpos);
        else if (sio__ieq(t, k, "POINT_DATA") || sio__ieq(t, k, "CELL_DATA")) {
            long long a;
            v.attr_mode = sio__ieq(t, k, "POINT_DATA") ? 1 : 2;
            if (!v.have_points) e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "attribute data before POINTS");
            else if (!(e = sio__rd_int(r, &a, "the attribute count")) && !(e = sio__check_count(b->err, a, 0, 0, kwline, kwpos, "attribute"))) {
                if (v.attr_mode == 1 && (size_t)a != b->nv) e = sio__fail(b->err, SIO_ERR_MALFORMED, kwline, kwpos, "POINT_DATA %lld but %lu points", a, (unsigned long)b->nv);
                else v.attr_count = (size_t)a;
            }
        } else if (sio__ieq(t, k, "METADATA")) {          /* VTK 8+: text lines up to a blank line */
            sio__next_line(r);
            while (r->pos < n) {
                size_t q = r->pos; int blank = 1;
                while (q < n && s[q] != '\n') { if (!sio__isspace(s[q])) blank = 0; q++; }
                sio__next_line(r);
                if (blank) break;
            }
        } else if (sio__ieq(t, k, "FIELD")) e = sio__vtk_field(&v, kwline, kwpos);
        else if (sio__vtk_is_keyword(t, k)) e = sio__vtk_attribute(&v, t, k, kwline, kwpos);
        else if (!r->bin) {     /* unknown section in ASCII: skip tokens up to a known keyword */
            for (;;) {
                size_t sp = r->pos, sl = r->line;
                k = sio__tok(r, &t);
                if (!k) break;
                if (sio__vtk_is_keyword(t, k)) { r->pos = sp; r->line = sl; break; }
            }
        } else {
            break;                 /* unknown binary section: its size is unknowable; keep what we have */
        }
        if (e) break;
    }
    if (!e && !v.have_points) e = sio__fail(b->err, SIO_ERR_TRUNCATED, SIO__LN(r), r->pos, "no POINTS section");
    return e;
}

/* ---------------------------------------------------------------- PLY */
#define SIO__PLY_MAXE 16
#define SIO__PLY_MAXP 32
typedef struct sio__plyprop { int ty, list, cty, role; } sio__plyprop;   /* role 1-3 x y z, 4 indices */
typedef struct sio__plyel { size_t count; int nprop, kind; sio__plyprop p[SIO__PLY_MAXP]; } sio__plyel;

static int sio__ply_type(const char *t, size_t n)
{
    if (sio__ieq(t, n, "char") || sio__ieq(t, n, "int8")) return SIO__I8;
    if (sio__ieq(t, n, "uchar") || sio__ieq(t, n, "uint8")) return SIO__U8;
    if (sio__ieq(t, n, "short") || sio__ieq(t, n, "int16")) return SIO__I16;
    if (sio__ieq(t, n, "ushort") || sio__ieq(t, n, "uint16")) return SIO__U16;
    if (sio__ieq(t, n, "int") || sio__ieq(t, n, "int32")) return SIO__I32;
    if (sio__ieq(t, n, "uint") || sio__ieq(t, n, "uint32")) return SIO__U32;
    if (sio__ieq(t, n, "float") || sio__ieq(t, n, "float32")) return SIO__F32;
    if (sio__ieq(t, n, "double") || sio__ieq(t, n, "float64")) return SIO__F64;
    return -1;
}
/* one value: binary (be: 0/1) or ASCII (be = -1) */
static sio_result sio__ply_val(sio__rd *r, int ty, int be, double *x)
{
    if (be < 0) return sio__rd_double(r, x, "a PLY value");
    if (r->n - r->pos < sio__tsize[ty]) return sio__fail(r->err, SIO_ERR_TRUNCATED, 0, r->pos, "PLY data ends inside an element");
    *x = sio__get(r->s + r->pos, ty, be);
    r->pos += sio__tsize[ty];
    return SIO_OK;
}

static sio_result sio__read_ply(sio__mb *b, const unsigned char *s, size_t n)
{
    sio__rd rr, *r = &rr; const char *t; size_t k; sio_result e = SIO_OK;
    sio__plyel el[SIO__PLY_MAXE]; int ne = 0, be = -1, i, j, ended = 0;
    sio__buf poly; sio__buf_init(&poly, b->al);
    rr.s = s; rr.n = n; rr.pos = 0; rr.line = 1; rr.err = b->err; rr.bin = 0; rr.al = b->al;
    k = sio__tok_line(r, &t);
    if (!sio__ieq(t, k, "ply")) return sio__fail(b->err, SIO_ERR_MALFORMED, 1, 0, "missing 'ply' magic");
    sio__next_line(r);
    while (r->pos < n) {
        size_t ln = r->line;
        k = sio__tok_line(r, &t);
        if (k == 0) { sio__next_line(r); continue; }
        if (sio__ieq(t, k, "comment") || sio__ieq(t, k, "obj_info")) { sio__next_line(r); continue; }
        if (sio__ieq(t, k, "end_header")) { sio__next_line(r); ended = 1; break; }
        if (sio__ieq(t, k, "format")) {
            k = sio__tok_line(r, &t);
            if (sio__ieq(t, k, "ascii")) be = -1;
            else if (sio__ieq(t, k, "binary_little_endian")) be = 0;
            else if (sio__ieq(t, k, "binary_big_endian")) be = 1;
            else return sio__fail(b->err, SIO_ERR_UNSUPPORTED, ln, 0, "unknown PLY format '%.*s'", (int)(k > 40 ? 40 : k), t);
        } else if (sio__ieq(t, k, "element")) {
            long long c;
            if (ne == SIO__PLY_MAXE) return sio__fail(b->err, SIO_ERR_UNSUPPORTED, ln, 0, "more than %d PLY elements", SIO__PLY_MAXE);
            k = sio__tok_line(r, &t);
            memset(&el[ne], 0, sizeof el[ne]);
            el[ne].kind = sio__ieq(t, k, "vertex") ? 1 : sio__ieq(t, k, "face") ? 2 : 0;
            k = sio__tok_line(r, &t);
            if (!sio__parse_int(t, k, &c)) return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "bad element count '%.*s'", (int)(k > 40 ? 40 : k), t);
            if ((e = sio__check_count(b->err, c, 0, 0, ln, 0, "element"))) return e;
            el[ne].count = (size_t)c;
            ne++;
        } else if (sio__ieq(t, k, "property")) {
            sio__plyprop *pp;
            if (ne == 0) return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "property before any element");
            if (el[ne - 1].nprop == SIO__PLY_MAXP) return sio__fail(b->err, SIO_ERR_UNSUPPORTED, ln, 0, "more than %d properties", SIO__PLY_MAXP);
            pp = &el[ne - 1].p[el[ne - 1].nprop++];
            memset(pp, 0, sizeof *pp);
            k = sio__tok_line(r, &t);
            if (sio__ieq(t, k, "list")) {
                pp->list = 1;
                k = sio__tok_line(r, &t);
                pp->cty = sio__ply_type(t, k);
                if (pp->cty < 0 || pp->cty >= SIO__F32) return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "bad list count type '%.*s'", (int)(k > 40 ? 40 : k), t);
                k = sio__tok_line(r, &t);
            }
            pp->ty = sio__ply_type(t, k);
            if (pp->ty < 0) return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "bad property type '%.*s'", (int)(k > 40 ? 40 : k), t);
            k = sio__tok_line(r, &t);
            if (!k) return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "property without a name");
            if (el[ne - 1].kind == 1 && !pp->list) pp->role = sio__ieq(t, k, "x") ? 1 : sio__ieq(t, k, "y") ? 2 : sio__ieq(t, k, "z") ? 3 : 0;
            if (el[ne - 1].kind == 2 && pp->list && (sio__ieq(t, k, "vertex_indices") || sio__ieq(t, k, "vertex_index"))) {
                if (pp->ty >= SIO__F32) return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "vertex indices must be integers");
                pp->role = 4;
            }
        } else {
            return sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "unknown PLY header line '%.*s'", (int)(k > 40 ? 40 : k), t);
        }
        sio__next_line(r);
    }
    if (!ended) return sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "PLY header has no end_header");
    rr.bin = be >= 0;
    for (i = 0; i < ne; i++) {   /* plausibility of counts before anything is allocated */
        size_t minb = 0; int hx = 0;
        for (j = 0; j < el[i].nprop; j++) { minb += be < 0 ? 2u : sio__tsize[el[i].p[j].list ? el[i].p[j].cty : el[i].p[j].ty]; hx |= 1 << el[i].p[j].role; }
        if ((e = sio__check_count(b->err, (long long)el[i].count, minb, n - r->pos + 1, SIO__LN(r), r->pos, "PLY element"))) return e;
        if (el[i].kind == 1 && (hx & 14) != 14) return sio__fail(b->err, SIO_ERR_MALFORMED, 0, 0, "PLY vertex element lacks x, y or z");
        if (el[i].kind == 1 && !sio__reserve(&b->v, el[i].count * 3 * sizeof(sio_real))) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for vertices");
    }
    for (i = 0; i < ne && !e; i++) {
        size_t c;
        for (c = 0; c < el[i].count && !e; c++) {
            double xyz[4] = {0, 0, 0, 0}; size_t at, atl;
            if (be < 0) sio__skip_ws(r);
            at = r->pos; atl = SIO__LN(r);
            poly.n = 0;
            for (j = 0; j < el[i].nprop && !e; j++) {
                const sio__plyprop *pp = &el[i].p[j]; double x;
                if (!pp->list) { if ((e = sio__ply_val(r, pp->ty, be, &x))) break; if (pp->role) xyz[pp->role] = x; continue; }
                if ((e = sio__ply_val(r, pp->cty, be, &x))) break;
                if (!(x >= 0) || x != floor(x) || (be >= 0 && x > (double)((r->n - r->pos) / sio__tsize[pp->ty])) || (be < 0 && x > (double)((r->n - r->pos) / 2 + 1))) {
                    e = sio__fail(b->err, SIO_ERR_MALFORMED, atl, at, "bad list length %.17g", x); break;
                }
                {
                    size_t m2 = (size_t)x, q;
                    if (pp->role == 4 && !sio__reserve(&poly, m2 * 4)) { e = sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory"); break; }
                    for (q = 0; q < m2 && !e; q++) {
                        double v = 0.0;
                        if ((e = sio__ply_val(r, pp->ty, be, &v))) break;
                        if (pp->role == 4) {
                            uint32_t u;
                            if (!(v >= 0) || v >= 4294967295.0) { e = sio__fail(b->err, SIO_ERR_RANGE, atl, at, "face %lu: vertex index %.17g out of range", (unsigned long)c, v); break; }
                            u = (uint32_t)v; memcpy(poly.p + 4 * q, &u, 4);
                        }
                    }
                    if (pp->role == 4) poly.n = m2 * 4;
                }
            }
            if (e) break;
            if (el[i].kind == 1) e = sio__mb_vertex(b, xyz[1], xyz[2], xyz[3], atl, at);
            else if (el[i].kind == 2 && poly.n) {
                size_t q, m2 = poly.n / 4;
                uint32_t *ix = (uint32_t *)(void *)poly.p;
                for (q = 0; q < m2; q++) if (ix[q] >= b->nv && i > 0 && el[0].kind == 1) { e = sio__fail(b->err, SIO_ERR_RANGE, atl, at, "face %lu: vertex index %lu out of range (%lu vertices)", (unsigned long)c, (unsigned long)ix[q], (unsigned long)b->nv); break; }
                if (!e) e = sio__mb_poly(b, ix, m2);
            }
        }
    }
    sio__dealloc(b->al, poly.p);
    return e;
}

/* ---------------------------------------------------------------- STL */
/* Weld corner positions (3 per triangle) exactly, in first-appearance order. */
static sio_result sio__weld(sio__mb *b, const double *cor, size_t nc)
{
    size_t cap = 16, i; uint32_t *h; sio_result e = SIO_OK;
    if (nc > SIO_MAX_ELEMENTS) return sio__fail(b->err, SIO_ERR_LIMIT, 0, 0, "more than %lu corners (the reader's limit)", (unsigned long)SIO_MAX_ELEMENTS);
    while (cap < 2 * nc) cap *= 2;
    h = (uint32_t *)sio__alloc(b->al, cap * sizeof(uint32_t));
    if (!h) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for welding");
    memset(h, 0, cap * sizeof(uint32_t));
    if (!sio__reserve(&b->t, nc * sizeof(uint32_t))) { sio__dealloc(b->al, h); return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for triangles"); }
    for (i = 0; i < nc && !e; i++) {
        sio_real q[3]; uint64_t hv = 1469598103934665603ull; size_t j, slot; const unsigned char *qb = (const unsigned char *)q;
        for (j = 0; j < 3; j++) { q[j] = (sio_real)cor[3 * i + j]; if (q[j] == 0) q[j] = 0; } /* -0 welds with +0 */
        for (j = 0; j < sizeof q; j++) { hv ^= qb[j]; hv *= 1099511628211ull; }   /* FNV-1a */
        slot = (size_t)(hv ^ (hv >> 29)) & (cap - 1);
        for (;;) {
            uint32_t id = h[slot];
            if (!id) {
                if ((e = sio__mb_vertex(b, (double)q[0], (double)q[1], (double)q[2], 0, 0))) break;
                h[slot] = (uint32_t)b->nv;
                id = (uint32_t)b->nv;
            } else if (memcmp((sio_real *)(void *)b->v.p + 3 * (id - 1), q, sizeof q) != 0) {
                slot = (slot + 1) & (cap - 1); continue;
            }
            id--; memcpy(b->t.p + b->t.n, &id, 4); b->t.n += 4;
            break;
        }
    }
    sio__dealloc(b->al, h);
    if (!e) b->nt = nc / 3;
    return e;
}

static sio_result sio__read_stl(sio__mb *b, const unsigned char *s, size_t n)
{
    sio__rd rr, *r = &rr; sio__buf cor; sio_result e = SIO_OK; size_t i, k; const char *t;
    int ascii = n >= 5 && sio__ieq((const char *)s, 5, "solid");
    sio__buf_init(&cor, b->al);
    if (n >= 84) {
        size_t cnt = (size_t)s[80] | ((size_t)s[81] << 8) | ((size_t)s[82] << 16) | ((size_t)s[83] << 24);
        if (cnt <= (n - 84) / 50 && 84 + 50 * cnt == n) ascii = 0;
    }
    if (!ascii) {
        size_t cnt;
        if (n < 84) return sio__fail(b->err, SIO_ERR_TRUNCATED, 0, n, "binary STL shorter than its 84-byte header");
        cnt = (size_t)s[80] | ((size_t)s[81] << 8) | ((size_t)s[82] << 16) | ((size_t)s[83] << 24);
        if (cnt > (n - 84) / 50) return sio__fail(b->err, SIO_ERR_TRUNCATED, 0, 80, "binary STL: %lu triangles need %lu bytes, file has %lu", (unsigned long)cnt, (unsigned long)(cnt * 50 + 84), (unsigned long)n);
        if (cnt > SIO_MAX_ELEMENTS) return sio__fail(b->err, SIO_ERR_LIMIT, 0, 80, "triangle count exceeds the reader's limit of %lu", (unsigned long)SIO_MAX_ELEMENTS);
        if (!sio__reserve(&cor, cnt * 9 * sizeof(double))) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory");
        for (i = 0; i < cnt; i++) {
            size_t j;
            for (j = 0; j < 9; j++) {
                double x = sio__get(s + 84 + 50 * i + 12 + 4 * j, SIO__F32, 0);
                if (!(x - x == 0)) { sio__dealloc(b->al, cor.p); return sio__fail(b->err, SIO_ERR_NONFINITE, 0, 84 + 50 * i + 12 + 4 * j, "triangle %lu has a non-finite coordinate", (unsigned long)i); }
                memcpy(cor.p + cor.n, &x, 8); cor.n += 8;
            }
        }
    } else {
        int in_solid = 0, done = 0;
        rr.s = s; rr.n = n; rr.pos = 0; rr.line = 1; rr.err = b->err; rr.bin = 0; rr.al = b->al;
        for (;;) {
            k = sio__tok(r, &t);
            if (!k) break;
            if (!in_solid) {
                if (!sio__ieq(t, k, "solid")) { e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "expected 'solid', found '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
                sio__next_line(r); in_solid = 1; done = 0; continue;
            }
            if (sio__ieq(t, k, "endsolid")) { sio__next_line(r); in_solid = 0; done = 1; continue; }
            if (!sio__ieq(t, k, "facet")) { e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "expected 'facet', found '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
            {
                double nn[3], p0[3], p1[3], p2[3]; size_t nvert = 0, ln = r->line;
                k = sio__tok(r, &t);
                if (!sio__ieq(t, k, "normal")) { e = sio__fail(b->err, k ? SIO_ERR_MALFORMED : SIO_ERR_TRUNCATED, r->line, 0, "expected 'normal'"); break; }
                if ((e = sio__rd_double(r, &nn[0], "a normal")) || (e = sio__rd_double(r, &nn[1], "a normal")) || (e = sio__rd_double(r, &nn[2], "a normal"))) break;
                k = sio__tok(r, &t);
                if (!sio__ieq(t, k, "outer")) { e = sio__fail(b->err, k ? SIO_ERR_MALFORMED : SIO_ERR_TRUNCATED, r->line, 0, "expected 'outer loop'"); break; }
                k = sio__tok(r, &t);
                if (!sio__ieq(t, k, "loop")) { e = sio__fail(b->err, k ? SIO_ERR_MALFORMED : SIO_ERR_TRUNCATED, r->line, 0, "expected 'outer loop'"); break; }
                for (;;) {
                    double *dst;
                    k = sio__tok(r, &t);
                    if (!k) { e = sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "file ends inside a facet"); break; }
                    if (sio__ieq(t, k, "endloop")) break;
                    if (!sio__ieq(t, k, "vertex")) { e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "expected 'vertex' or 'endloop', found '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
                    dst = nvert == 0 ? p0 : nvert == 1 ? p1 : p2;
                    if ((e = sio__rd_double(r, &dst[0], "a vertex")) || (e = sio__rd_double(r, &dst[1], "a vertex")) || (e = sio__rd_double(r, &dst[2], "a vertex"))) break;
                    if (!(dst[0] - dst[0] == 0 && dst[1] - dst[1] == 0 && dst[2] - dst[2] == 0)) { e = sio__fail(b->err, SIO_ERR_NONFINITE, r->line, 0, "non-finite vertex coordinate"); break; }
                    nvert++;
                    if (nvert >= 3) {   /* fan: (p0, p1, p2), then p1 = p2 */
                        if (!sio__reserve(&cor, 72)) { e = sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory"); break; }
                        if (cor.n / 72 >= SIO_MAX_ELEMENTS) { e = sio__fail(b->err, SIO_ERR_LIMIT, r->line, 0, "too many triangles"); break; }
                        memcpy(cor.p + cor.n, p0, 24); memcpy(cor.p + cor.n + 24, p1, 24); memcpy(cor.p + cor.n + 48, p2, 24);
                        cor.n += 72;
                        memcpy(p1, p2, sizeof p1);
                    }
                }
                if (e) break;
                (void)ln;
                k = sio__tok(r, &t);
                if (!sio__ieq(t, k, "endfacet")) { e = sio__fail(b->err, k ? SIO_ERR_MALFORMED : SIO_ERR_TRUNCATED, r->line, 0, "expected 'endfacet'"); break; }
            }
        }
        if (!e && (in_solid || !done)) e = sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "ASCII STL ends without 'endsolid'");
    }
    if (!e) e = sio__weld(b, (const double *)(void *)cor.p, cor.n / 24);
    sio__dealloc(b->al, cor.p);
    return e;
}

/* ---------------------------------------------------------------- OBJ */
static sio_result sio__read_obj(sio__mb *b, const unsigned char *s, size_t n)
{
    sio__rd rr, *r = &rr; sio__buf poly; sio_result e = SIO_OK; size_t k; const char *t;
    rr.s = s; rr.n = n; rr.pos = 0; rr.line = 1; rr.err = b->err; rr.bin = 0; rr.al = b->al;
    sio__buf_init(&poly, b->al);
    while (r->pos < n && !e) {
        k = sio__tok_line(r, &t);
        if (k == 1 && t[0] == 'v') {
            double x[3]; int j;
            for (j = 0; j < 3 && !e; j++) {
                k = sio__tok_line(r, &t);
                if (!k) e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "vertex needs 3 coordinates");
                else if (!sio__parse_double(t, k, &x[j])) e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "bad coordinate '%.*s'", (int)(k > 40 ? 40 : k), t);
            }
            if (!e) e = sio__mb_vertex(b, x[0], x[1], x[2], r->line, 0);
        } else if (k == 1 && t[0] == 'f') {
            size_t m2 = 0;
            poly.n = 0;
            for (;;) {
                long long v; size_t q = 0; uint32_t u;
                k = sio__tok_line(r, &t);
                if (!k || t[0] == '#') break;
                while (q < k && t[q] != '/') q++;
                if (!sio__parse_int(t, q, &v) || v == 0) { e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "bad face index '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
                if (v < 0) v += (long long)b->nv; else v -= 1;   /* negative: relative to the end */
                if (v < 0 || (unsigned long long)v >= (unsigned long long)b->nv) { e = sio__fail(b->err, SIO_ERR_RANGE, r->line, 0, "face index '%.*s' out of range (%lu vertices so far)", (int)(k > 40 ? 40 : k), t, (unsigned long)b->nv); break; }
                if (!sio__reserve(&poly, 4)) { e = sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory"); break; }
                u = (uint32_t)v; memcpy(poly.p + poly.n, &u, 4); poly.n += 4; m2++;
            }
            if (!e) e = sio__mb_poly(b, (const uint32_t *)(void *)poly.p, m2);
        }
        sio__next_line(r);
    }
    sio__dealloc(b->al, poly.p);
    return e;
}

/* ---------------------------------------------------------------- OFF */
/* next token on this line; a '#' starts a comment */
static size_t sio__tok_nc(sio__rd *r, const char **t)
{
    size_t k = sio__tok_line(r, t);
    if (k && (*t)[0] == '#') { r->pos -= k; while (r->pos < r->n && r->s[r->pos] != '\n') r->pos++; return 0; }
    return k;
}
/* go to the next line that has a token; 0 at end of file */
static size_t sio__tok_nextline(sio__rd *r, const char **t)
{
    for (;;) {
        size_t k = sio__tok_nc(r, t);
        if (k) return k;
        if (r->pos >= r->n) return 0;
        sio__next_line(r);
    }
}
static sio_result sio__read_off(sio__mb *b, const unsigned char *s, size_t n)
{
    sio__rd rr, *r = &rr; sio__buf poly; sio_result e = SIO_OK; size_t k, i; const char *t;
    long long cnt[3];
    rr.s = s; rr.n = n; rr.pos = 0; rr.line = 1; rr.err = b->err; rr.bin = 0; rr.al = b->al;
    sio__buf_init(&poly, b->al);
    k = sio__tok_nextline(r, &t);
    if (k < 3 || !sio__ieq(t + k - 3, 3, "OFF")) return sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "missing OFF header");
    for (i = 0; i + 3 < k; i++) if (t[i] == '4' || t[i] == 'n') return sio__fail(b->err, SIO_ERR_UNSUPPORTED, r->line, 0, "'%.*s' (4-D or n-D OFF) is not supported", (int)(k > 40 ? 40 : k), t);
    for (i = 0; i < 3; i++) {
        k = sio__tok_nc(r, &t);
        if (!k) { if (r->pos < n) sio__next_line(r); k = sio__tok_nextline(r, &t); }
        if (!k) return sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "file ends inside the OFF counts");
        if (!sio__parse_int(t, k, &cnt[i])) return sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "bad OFF count '%.*s'", (int)(k > 40 ? 40 : k), t);
    }
    if ((e = sio__check_count(b->err, cnt[0], 6, n - r->pos + 1, r->line, 0, "vertex"))) return e;
    if ((e = sio__check_count(b->err, cnt[1], 2, n - r->pos + 1, r->line, 0, "face"))) return e;
    if (!sio__reserve(&b->v, (size_t)cnt[0] * 3 * sizeof(sio_real))) return sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory for vertices");
    sio__next_line(r);
    for (i = 0; i < (size_t)cnt[0] && !e; i++) {
        double x[3]; int j;
        for (j = 0; j < 3; j++) {
            k = j ? sio__tok_nc(r, &t) : sio__tok_nextline(r, &t);
            if (!k) { e = sio__fail(b->err, r->pos >= n ? SIO_ERR_TRUNCATED : SIO_ERR_MALFORMED, r->line, 0, "vertex %lu needs 3 coordinates", (unsigned long)i); break; }
            if (!sio__parse_double(t, k, &x[j])) { e = sio__fail(b->err, SIO_ERR_MALFORMED, r->line, 0, "bad coordinate '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
        }
        if (!e) e = sio__mb_vertex(b, x[0], x[1], x[2], r->line, 0);
        sio__next_line(r);
    }
    for (i = 0; i < (size_t)cnt[1] && !e; i++) {
        long long c, v; size_t q, ln;
        k = sio__tok_nextline(r, &t); ln = r->line;
        if (!k) { e = sio__fail(b->err, SIO_ERR_TRUNCATED, r->line, 0, "file ends before face %lu", (unsigned long)i); break; }
        if (!sio__parse_int(t, k, &c) || c < 0 || (unsigned long long)c > (n - r->pos) / 2 + 1) { e = sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "bad face size '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
        poly.n = 0;
        if (!sio__reserve(&poly, (size_t)c * 4)) { e = sio__fail(b->err, SIO_ERR_NOMEM, 0, 0, "out of memory"); break; }
        for (q = 0; q < (size_t)c; q++) {
            uint32_t u;
            k = sio__tok_nc(r, &t);
            if (!k) { e = sio__fail(b->err, r->pos >= n ? SIO_ERR_TRUNCATED : SIO_ERR_MALFORMED, ln, 0, "face %lu has fewer than %lld indices", (unsigned long)i, c); break; }
            if (!sio__parse_int(t, k, &v)) { e = sio__fail(b->err, SIO_ERR_MALFORMED, ln, 0, "bad index '%.*s'", (int)(k > 40 ? 40 : k), t); break; }
            if (v < 0 || (unsigned long long)v >= (unsigned long long)b->nv) { e = sio__fail(b->err, SIO_ERR_RANGE, ln, 0, "face %lu: index %lld out of range (%lu vertices)", (unsigned long)i, v, (unsigned long)b->nv); break; }
            u = (uint32_t)v; memcpy(poly.p + 4 * q, &u, 4);
        }
        if (!e) e = sio__mb_poly(b, (const uint32_t *)(void *)poly.p, (size_t)c);
        sio__next_line(r);
    }
    sio__dealloc(b->al, poly.p);
    return e;
}

/* ---------------------------------------------------------------- dispatch */
static sio_format sio__detect_mesh(const unsigned char *s, size_t n)
{
    size_t i = 0, j;
    if (n >= 5 && memcmp(s, "# vtk", 5) == 0) return SIO_VTK;
    if (n >= 4 && memcmp(s, "ply", 3) == 0 && (s[3] == '\n' || s[3] == '\r')) return SIO_PLY;
    if (n >= 84) {
        size_t cnt = (size_t)s[80] | ((size_t)s[81] << 8) | ((size_t)s[82] << 16) | ((size_t)s[83] << 24);
        if (cnt <= (n - 84) / 50 && 84 + 50 * cnt == n) return SIO_STL;
    }
    for (;;) {   /* skip blank and '#' comment lines */
        while (i < n && sio__isspace(s[i])) i++;
        if (i < n && s[i] == '#') { while (i < n && s[i] != '\n') i++; continue; }
        break;
    }
    j = i;
    while (j < n && !sio__isspace(s[j])) j++;
    if (j - i >= 3 && j - i <= 6 && sio__ieq((const char *)s + j - 3, 3, "OFF") && s[i] != '#') return SIO_OFF;
    if (n - i >= 5 && sio__ieq((const char *)s + i, 5, "solid")) return SIO_STL;
    return SIO_AUTO;
}
static int sio__looks_obj(const unsigned char *s, size_t n)
{
    size_t i = 0;
    while (i < n) {  /* first line that is not blank or a comment */
        while (i < n && sio__isspace(s[i])) i++;
        if (i < n && s[i] == '#') { while (i < n && s[i] != '\n') i++; continue; }
        break;
    }
    if (n - i < 2) return 0;
    return ((s[i] == 'v' || s[i] == 'f' || s[i] == 'o' || s[i] == 'g' || s[i] == 's') && (s[i + 1] == ' ' || s[i + 1] == '\t' || s[i + 1] == 'n' || s[i + 1] == 't')) ||
           (n - i >= 6 && (memcmp(s + i, "mtllib", 6) == 0 || memcmp(s + i, "usemtl", 6) == 0));
}

SHAPE_IO_DEF sio_result sio_read_mesh_mem_ex(sio_mesh *m, const void *data, size_t size, sio_format fmt, sio_error *err,
                                             const sio_allocator *a)
{
    sio__mb b; sio_result e; const unsigned char *s = (const unsigned char *)data;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!m || (!data && size)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_read_mesh_mem: NULL argument");
    memset(m, 0, sizeof *m);
    memset(&b, 0, sizeof b); b.err = err; b.al = a; b.v.al = a; b.t.al = a;
    if (fmt == SIO_AUTO) fmt = sio__detect_mesh(s, size);
    if (fmt == SIO_AUTO && sio__looks_obj(s, size)) fmt = SIO_OBJ;
    switch (fmt) {
    case SIO_VTK: case SIO_VTK_ASCII: e = sio__read_vtk(&b, s, size); break;
    case SIO_PLY: case SIO_PLY_ASCII: e = sio__read_ply(&b, s, size); break;
    case SIO_STL: case SIO_STL_ASCII: e = sio__read_stl(&b, s, size); break;
    case SIO_OBJ: e = sio__read_obj(&b, s, size); break;
    case SIO_OFF: e = sio__read_off(&b, s, size); break;
    case SIO_AUTO: e = sio__fail(err, SIO_ERR_FORMAT, 0, 0, "mesh format not recognised from the content"); break;
    default: e = sio__fail(err, SIO_ERR_ARG, 0, 0, "unknown mesh format %d", (int)fmt); break;
    }
    if (e) { sio__mb_free(&b); return e; }
    return sio__mb_finish(&b, m);
}

SHAPE_IO_DEF sio_result sio_read_points_mem_ex(sio_real *v, size_t cap, size_t *nv, const void *data, size_t size,
                                               sio_format fmt, sio_error *err, const sio_allocator *a)
{
    sio__mb b; sio_result e; const unsigned char *s = (const unsigned char *)data;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!nv || (!data && size) || (!v && cap)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_read_points_mem: NULL argument");
    *nv = 0;
    if (fmt == SIO_AUTO) fmt = sio__detect_mesh(s, size);
    if (fmt == SIO_AUTO && sio__looks_obj(s, size)) fmt = SIO_OBJ;
    if (fmt != SIO_VTK && fmt != SIO_VTK_ASCII) {   /* the whole mesh, then a copy */
        sio_mesh m;
        if ((e = sio_read_mesh_mem_ex(&m, data, size, fmt, err, a))) return e;
        *nv = m.nv;
        if (m.nv > cap) e = sio__fail(err, SIO_ERR_CAPACITY, 0, 0, "%lu points, room for %lu", (unsigned long)m.nv, (unsigned long)cap);
        else if (m.nv) memcpy(v, m.v, 3 * m.nv * sizeof(sio_real));
        sio_mesh_free(&m);
        return e;
    }
    memset(&b, 0, sizeof b); b.err = err; b.al = a; b.v.al = a; b.t.al = a;
    b.points_only = 1; b.dst = v; b.dst_cap = cap;
    e = sio__read_vtk(&b, s, size);
    if (!e || e == SIO_ERR_CAPACITY) *nv = b.nv;
    sio__mb_free(&b);   /* the cells' and attributes' scratch only: v is the caller's */
    return e;
}
SHAPE_IO_DEF sio_result sio_read_points_mem(sio_real *v, size_t cap, size_t *nv, const void *data, size_t size,
                                            sio_format fmt, sio_error *err)
{
    return sio_read_points_mem_ex(v, cap, nv, data, size, fmt, err, NULL);
}

/* ---------------------------------------------------------------- writers */
static sio_result sio__check_mesh(const sio_mesh *m, sio_error *err)
{
    size_t i;
    if (!m || (m->nv && !m->v) || (m->nt && !m->t)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "mesh with NULL arrays");
    if (m->nv > SIO_MAX_ELEMENTS || m->nt > SIO_MAX_ELEMENTS) return sio__fail(err, SIO_ERR_LIMIT, 0, 0, "mesh larger than the limit of %lu vertices or triangles", (unsigned long)SIO_MAX_ELEMENTS);
    for (i = 0; i < 3 * m->nv; i++) if (!(m->v[i] - m->v[i] == 0)) return sio__fail(err, SIO_ERR_NONFINITE, 0, 0, "vertex %lu is not finite", (unsigned long)(i / 3));
    for (i = 0; i < 3 * m->nt; i++) if (m->t[i] >= m->nv) return sio__fail(err, SIO_ERR_RANGE, 0, 0, "triangle %lu uses vertex %lu of %lu", (unsigned long)(i / 3), (unsigned long)m->t[i], (unsigned long)m->nv);
    return SIO_OK;
}

static int sio__w_vtk(sio__buf *o, const sio_mesh *m, int bin)
{
    size_t i; int ok = 1; unsigned char q[24];
    ok &= sio__printf(o, "# vtk DataFile Version 3.0\nshapekit mesh\n%s\nDATASET POLYDATA\nPOINTS %lu double\n", bin ? "BINARY" : "ASCII", (unsigned long)m->nv);
    for (i = 0; i < m->nv && ok; i++) {
        if (bin) { sio__put_f64(q, (double)m->v[3 * i], 1); sio__put_f64(q + 8, (double)m->v[3 * i + 1], 1); sio__put_f64(q + 16, (double)m->v[3 * i + 2], 1); ok &= sio__put(o, q, 24); }
        else ok &= sio__printf(o, "%.17g %.17g %.17g\n", (double)m->v[3 * i], (double)m->v[3 * i + 1], (double)m->v[3 * i + 2]);
    }
    if (bin) ok &= sio__put(o, "\n", 1);
    ok &= sio__printf(o, "POLYGONS %lu %lu\n", (unsigned long)m->nt, (unsigned long)(4 * m->nt));
    for (i = 0; i < m->nt && ok; i++) {
        if (bin) { sio__put_u32(q, 3, 1); sio__put_u32(q + 4, m->t[3 * i], 1); sio__put_u32(q + 8, m->t[3 * i + 1], 1); sio__put_u32(q + 12, m->t[3 * i + 2], 1); ok &= sio__put(o, q, 16); }
        else ok &= sio__printf(o, "3 %lu %lu %lu\n", (unsigned long)m->t[3 * i], (unsigned long)m->t[3 * i + 1], (unsigned long)m->t[3 * i + 2]);
    }
    if (bin) ok &= sio__put(o, "\n", 1);
    if (m->scalars && ok) {
        char name[64]; size_t k = 0;
        for (i = 0; i < sizeof name - 1 && m->scalars_name[i]; i++) {   /* VTK names cannot hold blanks */
            char c = m->scalars_name[i];
            name[k++] = (c > 32 && c < 127) ? c : '_';
        }
        if (!k) { memcpy(name, "scalars", 7); k = 7; }
        name[k] = 0;
        ok &= sio__printf(o, "POINT_DATA %lu\nSCALARS %s double 1\nLOOKUP_TABLE default\n", (unsigned long)m->nv, name);
        for (i = 0; i < m->nv && ok; i++) {
            if (bin) { sio__put_f64(q, (double)m->scalars[i], 1); ok &= sio__put(o, q, 8); }
            else ok &= sio__printf(o, "%.17g\n", (double)m->scalars[i]);
        }
        if (bin) ok &= sio__put(o, "\n", 1);
    }
    return ok;
}
static int sio__w_ply(sio__buf *o, const sio_mesh *m, int bin)
{
    size_t i; int ok = 1; unsigned char q[16];
    ok &= sio__printf(o, "ply\nformat %s 1.0\ncomment shapekit\nelement vertex %lu\nproperty float x\nproperty float y\nproperty float z\n",
                      bin ? "binary_little_endian" : "ascii", (unsigned long)m->nv);
    ok &= sio__printf(o, "element face %lu\nproperty list uchar int vertex_indices\nend_header\n", (unsigned long)m->nt);
    for (i = 0; i < m->nv && ok; i++) {
        float f[3]; int j;
        for (j = 0; j < 3; j++) f[j] = (float)m->v[3 * i + j];
        if (bin) { sio__put_f32(q, f[0], 0); sio__put_f32(q + 4, f[1], 0); sio__put_f32(q + 8, f[2], 0); ok &= sio__put(o, q, 12); }
        else ok &= sio__printf(o, "%.9g %.9g %.9g\n", (double)f[0], (double)f[1], (double)f[2]);
    }
    for (i = 0; i < m->nt && ok; i++) {
        if (bin) { q[0] = 3; sio__put_u32(q + 1, m->t[3 * i], 0); sio__put_u32(q + 5, m->t[3 * i + 1], 0); sio__put_u32(q + 9, m->t[3 * i + 2], 0); ok &= sio__put(o, q, 13); }
        else ok &= sio__printf(o, "3 %lu %lu %lu\n", (unsigned long)m->t[3 * i], (unsigned long)m->t[3 * i + 1], (unsigned long)m->t[3 * i + 2]);
    }
    return ok;
}
static void sio__normal(const sio_mesh *m, size_t i, double nn[3])
{
    const sio_real *a = m->v + 3 * m->t[3 * i], *b = m->v + 3 * m->t[3 * i + 1], *c = m->v + 3 * m->t[3 * i + 2];
    double u[3], w[3], l; int j;
    for (j = 0; j < 3; j++) { u[j] = (double)b[j] - (double)a[j]; w[j] = (double)c[j] - (double)a[j]; }
    nn[0] = u[1] * w[2] - u[2] * w[1]; nn[1] = u[2] * w[0] - u[0] * w[2]; nn[2] = u[0] * w[1] - u[1] * w[0];
    l = sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
    if (l > 0 && l - l == 0) for (j = 0; j < 3; j++) nn[j] /= l; else nn[0] = nn[1] = nn[2] = 0;
}
static int sio__w_stl(sio__buf *o, const sio_mesh *m, int bin)
{
    size_t i; int ok = 1, j, c;
    if (bin) {
        unsigned char h[84]; memset(h, 0, sizeof h);
        memcpy(h, "shapekit binary STL", 19);
        sio__put_u32(h + 80, (uint32_t)m->nt, 0);
        ok &= sio__put(o, h, 84);
    } else ok &= sio__printf(o, "solid shapekit\n");
    for (i = 0; i < m->nt && ok; i++) {
        double nn[3]; sio__normal(m, i, nn);
        if (bin) {
            unsigned char q[50]; memset(q, 0, sizeof q);
            for (j = 0; j < 3; j++) sio__put_f32(q + 4 * j, (float)nn[j], 0);
            for (c = 0; c < 3; c++) for (j = 0; j < 3; j++) sio__put_f32(q + 12 + 12 * c + 4 * j, (float)m->v[3 * m->t[3 * i + c] + j], 0);
            ok &= sio__put(o, q, 50);
        } else {
            ok &= sio__printf(o, "facet normal %.9g %.9g %.9g\n outer loop\n", nn[0], nn[1], nn[2]);
            for (c = 0; c < 3; c++) { const sio_real *p = m->v + 3 * m->t[3 * i + c]; ok &= sio__printf(o, "  vertex %.17g %.17g %.17g\n", (double)p[0], (double)p[1], (double)p[2]); }
            ok &= sio__printf(o, " endloop\nendfacet\n");
        }
    }
    if (!bin) ok &= sio__printf(o, "endsolid shapekit\n");
    return ok;
}
static int sio__w_obj_off(sio__buf *o, const sio_mesh *m, int off)
{
    size_t i; int ok = 1;
    if (off) ok &= sio__printf(o, "OFF\n%lu %lu 0\n", (unsigned long)m->nv, (unsigned long)m->nt);
    else ok &= sio__printf(o, "# shapekit\n");
    for (i = 0; i < m->nv && ok; i++) ok &= sio__printf(o, "%s%.17g %.17g %.17g\n", off ? "" : "v ", (double)m->v[3 * i], (double)m->v[3 * i + 1], (double)m->v[3 * i + 2]);
    for (i = 0; i < m->nt && ok; i++) {
        unsigned long d = off ? 0 : 1;
        ok &= sio__printf(o, "%s %lu %lu %lu\n", off ? "3" : "f", m->t[3 * i] + d, m->t[3 * i + 1] + d, m->t[3 * i + 2] + d);
    }
    return ok;
}

SHAPE_IO_DEF sio_result sio_write_mesh_mem_ex(void **out, size_t *out_size, const sio_mesh *m, sio_format fmt, sio_error *err,
                                              const sio_allocator *a)
{
    sio__buf o; int ok; sio_result e;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!out || !out_size) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_write_mesh_mem: NULL output");
    *out = NULL; *out_size = 0;
    if ((e = sio__check_mesh(m, err))) return e;
    if (fmt == SIO_PLY || fmt == SIO_PLY_ASCII || fmt == SIO_STL) {   /* these store float */
        size_t i;
        for (i = 0; i < 3 * m->nv; i++) if (fabs((double)m->v[i]) > 3.4028234663852886e38)
            return sio__fail(err, SIO_ERR_RANGE, 0, 0, "vertex %lu does not fit in a float", (unsigned long)(i / 3));
    }
    sio__buf_init(&o, a);
    switch (fmt) {
    case SIO_VTK: case SIO_VTK_ASCII: ok = sio__w_vtk(&o, m, fmt == SIO_VTK); break;
    case SIO_PLY: case SIO_PLY_ASCII: ok = sio__w_ply(&o, m, fmt == SIO_PLY); break;
    case SIO_STL: case SIO_STL_ASCII: ok = sio__w_stl(&o, m, fmt == SIO_STL); break;
    case SIO_OBJ: case SIO_OFF: ok = sio__w_obj_off(&o, m, fmt == SIO_OFF); break;
    default: return sio__fail(err, SIO_ERR_ARG, 0, 0, "cannot write format %d", (int)fmt);
    }
    if (!ok) { sio__dealloc(a, o.p); return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory while writing"); }
    *out = o.p; *out_size = o.n;
    return SIO_OK;
}

/* ---------------------------------------------------------------- deflate (fixed Huffman, greedy LZ77) */
typedef struct sio__bw { sio__buf *o; uint64_t acc; int cnt; int ok; } sio__bw;
static void sio__bw_put(sio__bw *w, uint32_t bits, int k)
{
    w->acc |= (uint64_t)bits << w->cnt; w->cnt += k;
    while (w->cnt >= 8) {
        unsigned char c = (unsigned char)w->acc;
        if (w->ok && !sio__put(w->o, &c, 1)) w->ok = 0;
        w->acc >>= 8; w->cnt -= 8;
    }
}
static void sio__bw_code(sio__bw *w, uint32_t code, int len)   /* Huffman codes go MSB first */
{
    uint32_t r = 0; int i;
    for (i = 0; i < len; i++) r |= ((code >> i) & 1u) << (len - 1 - i);
    sio__bw_put(w, r, len);
}
static void sio__bw_lit(sio__bw *w, int x)   /* RFC 1951 3.2.6 fixed literal/length code */
{
    if (x < 144) sio__bw_code(w, 0x30u + (uint32_t)x, 8);
    else if (x < 256) sio__bw_code(w, 0x190u + (uint32_t)(x - 144), 9);
    else if (x < 280) sio__bw_code(w, (uint32_t)(x - 256), 7);
    else sio__bw_code(w, 0xC0u + (uint32_t)(x - 280), 8);
}
static int sio__deflate_fixed(sio__buf *o, const unsigned char *d, size_t n)
{
    enum { HB = 15, WIN = 32768, CHAIN = 16 };
    uint32_t *head = (uint32_t *)sio__alloc(o->al, ((size_t)1 << HB) * sizeof(uint32_t));
    uint32_t *prev = (uint32_t *)sio__alloc(o->al, (size_t)WIN * sizeof(uint32_t));
    sio__bw w; size_t i = 0;
    w.o = o; w.acc = 0; w.cnt = 0; w.ok = head && prev;
    if (!w.ok) { sio__dealloc(o->al, head); sio__dealloc(o->al, prev); return 0; }
    memset(head, 0, ((size_t)1 << HB) * sizeof(uint32_t));
    sio__bw_put(&w, 1, 1);   /* BFINAL */
    sio__bw_put(&w, 1, 2);   /* BTYPE = 01 fixed */
    while (i < n && w.ok) {
        size_t best = 0, bdist = 0;
        if (i + 3 <= n) {
            uint32_t h = (((uint32_t)d[i] << 16) | ((uint32_t)d[i + 1] << 8) | d[i + 2]) * 2654435761u >> (32 - HB);
            uint32_t cand = head[h]; int chain = CHAIN;
            while (cand && chain--) {
                size_t c = cand - 1, l = 0, maxl = n - i < 258 ? n - i : 258;
                if (i - c > WIN - 1) break;
                while (l < maxl && d[c + l] == d[i + l]) l++;
                if (l > best) { best = l; bdist = i - c; if (l == maxl) break; }
                cand = prev[c & (WIN - 1)];
                if (cand && cand - 1 >= c) break;
            }
            prev[i & (WIN - 1)] = head[h];
            head[h] = (uint32_t)(i + 1);
        }
        if (best >= 3) {
            int s = 28, ds = 29; size_t k;
            while (sio__len_base[s] > best) s--;
            sio__bw_lit(&w, 257 + s);
            sio__bw_put(&w, (uint32_t)(best - sio__len_base[s]), sio__len_extra[s]);
            while (sio__dist_base[ds] > bdist) ds--;
            sio__bw_code(&w, (uint32_t)ds, 5);
            sio__bw_put(&w, (uint32_t)(bdist - sio__dist_base[ds]), sio__dist_extra[ds]);
            for (k = 1; k < best; k++) {   /* index the skipped positions too */
                size_t q = i + k;
                if (q + 3 <= n) {
                    uint32_t h = (((uint32_t)d[q] << 16) | ((uint32_t)d[q + 1] << 8) | d[q + 2]) * 2654435761u >> (32 - HB);
                    prev[q & (WIN - 1)] = head[h]; head[h] = (uint32_t)(q + 1);
                }
            }
            i += best;
        } else {
            sio__bw_lit(&w, d[i]); i++;
        }
    }
    sio__bw_lit(&w, 256);
    sio__bw_put(&w, 0, 7);   /* flush to a byte boundary */
    sio__dealloc(o->al, head); sio__dealloc(o->al, prev);
    return w.ok;
}
SHAPE_IO_DEF sio_result sio_gzip_mem_ex(void **out, size_t *out_size, const void *data, size_t size, sio_error *err,
                                        const sio_allocator *a)
{
    static const unsigned char hdr[10] = {0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 255};
    sio__buf o; unsigned char tr[8]; uint32_t crc;
    if (!out || !out_size || (!data && size)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_gzip_mem: NULL argument");
    *out = NULL; *out_size = 0;
    if (size > 0xFFFFFFFFu) return sio__fail(err, SIO_ERR_LIMIT, 0, 0, "gzip input above 4 GiB");
    sio__buf_init(&o, a);
    crc = sio_crc32(0, data, size);
    sio__put_u32(tr, crc, 0); sio__put_u32(tr + 4, (uint32_t)size, 0);
    if (!sio__put(&o, hdr, 10) || !sio__deflate_fixed(&o, (const unsigned char *)data, size) || !sio__put(&o, tr, 8)) {
        sio__dealloc(a, o.p); return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory while compressing");
    }
    *out = o.p; *out_size = o.n;
    return SIO_OK;
}

/* ---------------------------------------------------------------- volumes */
SHAPE_IO_DEF void sio_volume_free(sio_volume *v)
{
    sio_allocator al;
    if (!v) return;
    al = v->alloc;
    sio__dealloc(&al, v->data);
    memset(v, 0, sizeof *v);
}
static void sio__vol_identity(sio_volume *v)
{
    int i;
    for (i = 0; i < 3; i++) { v->spacing[i] = 1; v->origin[i] = 0; }
    for (i = 0; i < 9; i++) v->direction[i] = (i % 4 == 0) ? 1 : 0;
}
/* world frame from a 3x4 affine (columns = index axes, last column = origin) */
static sio_result sio__vol_affine(sio_volume *v, const double a[12], sio_error *err)
{
    int i, j;
    for (j = 0; j < 3; j++) {
        double l = sqrt(a[j] * a[j] + a[4 + j] * a[4 + j] + a[8 + j] * a[8 + j]);
        if (!(l > 0) || !(l - l == 0)) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "degenerate or non-finite voxel axis %d in the affine", j);
        v->spacing[j] = l;
        for (i = 0; i < 3; i++) v->direction[3 * i + j] = a[4 * i + j] / l;
    }
    for (i = 0; i < 3; i++) { v->origin[i] = a[4 * i + 3]; if (!(v->origin[i] - v->origin[i] == 0)) return sio__fail(err, SIO_ERR_NONFINITE, 0, 0, "non-finite origin"); }
    return SIO_OK;
}
/* native world: 0 as stored/RAS, 1 LPS, 2 LAS -> output convention */
static void sio__vol_world(sio_volume *v, int native)
{
    int flip[3] = {0, 0, 0}, i, j;
    if (native == 1) flip[0] = flip[1] = 1;
    if (native == 2) flip[0] = 1;
#ifdef SIO_WORLD_LPS
    flip[0] ^= 1; flip[1] ^= 1;
#endif
    for (i = 0; i < 3; i++) if (flip[i]) {
        v->origin[i] = -v->origin[i];
        for (j = 0; j < 3; j++) v->direction[3 * i + j] = -v->direction[3 * i + j];
    }
}
/* Convert nvox raw values of type ty to float; scaling applied; non-finite results rejected. */
static sio_result sio__vol_fill(sio_volume *v, size_t nx, size_t ny, size_t nz, const unsigned char *src, size_t avail,
                                int ty, int be, double slope, double inter, size_t base_off, sio_error *err)
{
    size_t nvox, i, sz = sio__tsize[ty];
    if (nx == 0 || ny == 0 || nz == 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "volume has a zero dimension");
    if (nx > SIO_MAX_ELEMENTS || ny > SIO_MAX_ELEMENTS / nx || nz > SIO_MAX_ELEMENTS / (nx * ny))
        return sio__fail(err, SIO_ERR_LIMIT, 0, 0, "volume %lux%lux%lu exceeds the limit of %lu voxels", (unsigned long)nx, (unsigned long)ny, (unsigned long)nz, (unsigned long)SIO_MAX_ELEMENTS);
    nvox = nx * ny * nz;
    if (nvox > avail / sz) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base_off + avail, "voxel data needs %lu bytes, %lu present", (unsigned long)(nvox * sz), (unsigned long)avail);
    v->data = (float *)sio__alloc(&v->alloc, nvox * sizeof(float));
    if (!v->data) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory for %lu voxels", (unsigned long)nvox);
    for (i = 0; i < nvox; i++) {
        double x = sio__get(src + i * sz, ty, be) * slope + inter;
        float f = (float)x;
        if (!(f - f == 0)) { sio__dealloc(&v->alloc, v->data); v->data = NULL; return sio__fail(err, SIO_ERR_NONFINITE, 0, base_off + i * sz, "voxel %lu is not finite", (unsigned long)i); }
        v->data[i] = f;
    }
    v->nx = nx; v->ny = ny; v->nz = nz;
    return SIO_OK;
}

/* ---- NIfTI-1 (nifti1.h field offsets) */
static int sio__nii_type(int code)
{
    switch (code) {
    case 2: return SIO__U8; case 4: return SIO__I16; case 8: return SIO__I32; case 16: return SIO__F32;
    case 64: return SIO__F64; case 256: return SIO__I8; case 512: return SIO__U16; case 768: return SIO__U32;
    case 1024: return SIO__I64; case 1280: return SIO__U64;
    default: return -1;
    }
}
static sio_result sio__read_nifti(sio_volume *v, const unsigned char *s, size_t n, sio_error *err)
{
    int be, i, ty, dtype, qcode, scode;
    double dim[8], pix[8], voxoff, slope, inter, a[12];
    if (n < 348) return sio__fail(err, SIO_ERR_TRUNCATED, 0, n, "NIfTI header needs 348 bytes, file has %lu", (unsigned long)n);
    if (sio__get(s, SIO__I32, 0) == 348) be = 0;
    else if (sio__get(s, SIO__I32, 1) == 348) be = 1;
    else return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "sizeof_hdr is not 348");
    if (memcmp(s + 344, "n+1", 4) != 0) {
        if (memcmp(s + 344, "ni1", 4) == 0) return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 344, "two-file NIfTI (.hdr/.img) is not supported");
        return sio__fail(err, SIO_ERR_MALFORMED, 0, 344, "bad NIfTI magic");
    }
    for (i = 0; i < 8; i++) { dim[i] = sio__get(s + 40 + 2 * i, SIO__I16, be); pix[i] = sio__get(s + 76 + 4 * i, SIO__F32, be); }
    if (dim[0] < 1 || dim[0] > 7) return sio__fail(err, SIO_ERR_MALFORMED, 0, 40, "dim[0] = %g is not in 1..7", dim[0]);
    for (i = 1; i <= 7; i++) {
        if (i > dim[0]) dim[i] = 1;
        if (dim[i] < 1) return sio__fail(err, SIO_ERR_MALFORMED, 0, (size_t)(40 + 2 * i), "dim[%d] = %g", i, dim[i]);
    }
    dtype = (int)sio__get(s + 70, SIO__I16, be);
    ty = sio__nii_type(dtype);
    if (ty < 0) return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 70, "NIfTI datatype %d is not supported", dtype);
    if ((int)sio__get(s + 72, SIO__I16, be) != 8 * sio__tsize[ty]) return sio__fail(err, SIO_ERR_MALFORMED, 0, 72, "bitpix does not match datatype %d", dtype);
    voxoff = sio__get(s + 108, SIO__F32, be);
    if (!(voxoff >= 348) || voxoff != floor(voxoff) || voxoff > (double)n) return sio__fail(err, voxoff > (double)n ? SIO_ERR_TRUNCATED : SIO_ERR_MALFORMED, 0, 108, "vox_offset %g is invalid for a %lu-byte file", voxoff, (unsigned long)n);
    slope = sio__get(s + 112, SIO__F32, be); inter = sio__get(s + 116, SIO__F32, be);
    if (slope == 0 || !(slope - slope == 0) || !(inter - inter == 0)) { slope = 1; inter = 0; }   /* 0 means unscaled */
    qcode = (int)sio__get(s + 252, SIO__I16, be); scode = (int)sio__get(s + 254, SIO__I16, be);
    /* the spacing of a used axis: without qform/sform it is all there is (a 0 or NaN there was
       taken as 1 mm before 0.2.1: a silent wrong geometry); a qform scales by it too */
    for (i = 1; i <= 3 && i <= (int)dim[0]; i++) {
        if (scode <= 0 && !(pix[i] - pix[i] == 0))
            return sio__fail(err, SIO_ERR_MALFORMED, 0, (size_t)(76 + 4 * i), "pixdim[%d] = %g is not finite", i, pix[i]);
        if (scode <= 0 && qcode <= 0 && !(pix[i] > 0))
            return sio__fail(err, SIO_ERR_MALFORMED, 0, (size_t)(76 + 4 * i), "pixdim[%d] = %g (the voxel size along axis %d, no qform or sform "
                             "to take it from) must be positive", i, pix[i], i);
    }
    { sio_allocator keep = v->alloc; memset(v, 0, sizeof *v); v->alloc = keep; }
    sio__vol_identity(v);
    if (scode > 0) {
        for (i = 0; i < 12; i++) a[i] = sio__get(s + 280 + 4 * i, SIO__F32, be);
        if (sio__vol_affine(v, a, err)) return sio__fail(err, SIO_ERR_MALFORMED, 0, 280, "degenerate sform");
    } else if (qcode > 0) {   /* quaternion (nifti1.h, "METHOD 2") */
        double b = sio__get(s + 256, SIO__F32, be), c = sio__get(s + 260, SIO__F32, be), d = sio__get(s + 264, SIO__F32, be);
        double aa = 1 - (b * b + c * c + d * d), qfac = pix[0] < 0 ? -1 : 1, R[9]; int j;
        if (aa < 1e-7) { double l = sqrt(b * b + c * c + d * d); aa = 0; if (l > 0) { b /= l; c /= l; d /= l; } } else aa = sqrt(aa);
        R[0] = aa * aa + b * b - c * c - d * d; R[1] = 2 * (b * c - aa * d); R[2] = 2 * (b * d + aa * c);
        R[3] = 2 * (b * c + aa * d); R[4] = aa * aa + c * c - b * b - d * d; R[5] = 2 * (c * d - aa * b);
        R[6] = 2 * (b * d - aa * c); R[7] = 2 * (c * d + aa * b); R[8] = aa * aa + d * d - c * c - b * b;
        for (i = 0; i < 3; i++) for (j = 0; j < 3; j++) a[4 * i + j] = R[3 * i + j] * (pix[j + 1] > 0 ? pix[j + 1] : (pix[j + 1] < 0 ? -pix[j + 1] : 1)) * (j == 2 ? qfac : 1);
        a[3] = sio__get(s + 268, SIO__F32, be); a[7] = sio__get(s + 272, SIO__F32, be); a[11] = sio__get(s + 276, SIO__F32, be);
        if (sio__vol_affine(v, a, err)) return sio__fail(err, SIO_ERR_MALFORMED, 0, 256, "degenerate qform");
    } else {                  /* "METHOD 1": pixdim only */
        for (i = 0; i < 3; i++) v->spacing[i] = pix[i + 1] > 0 ? pix[i + 1] : 1;
    }
    sio__vol_world(v, 0);
    /* 4-D and up: the first volume */
    return sio__vol_fill(v, (size_t)dim[1], (size_t)dim[2], (size_t)dim[3], s + (size_t)voxoff, n - (size_t)voxoff, ty, be, slope, inter, (size_t)voxoff, err);
}

/* ---- header text helpers for MetaImage and NRRD */
typedef struct sio__vh {   /* what both text headers describe */
    size_t dims[3]; int ndim, ty, be, enc;        /* enc 0 raw, 1 gzip/zlib, 2 ascii */
    double spacing[3], origin[3], dir[9]; int have_dir, have_space, native;
    long long skip;                                /* bytes to skip in the data (-1: data at the end) */
    size_t csize;                                  /* compressed size (0 unknown) */
    char file[256]; size_t data_off;               /* data file ("" = attached at data_off) */
} sio__vh;

static void sio__vh_init(sio__vh *h)
{
    int i;
    memset(h, 0, sizeof *h);
    h->ty = -1; h->dims[0] = h->dims[1] = h->dims[2] = 1;
    for (i = 0; i < 3; i++) h->spacing[i] = 1;
    for (i = 0; i < 9; i++) h->dir[i] = (i % 4 == 0) ? 1 : 0;
}
/* up to k numbers from text t[0..n), separators: blanks, commas, parentheses */
static int sio__numbers(const char *t, size_t n, double *out, int k)
{
    size_t i = 0; int c = 0;
    while (i < n) {
        size_t st;
        while (i < n && (t[i] == ' ' || t[i] == '\t' || t[i] == ',' || t[i] == '(' || t[i] == ')' || t[i] == '\r')) i++;
        if (i >= n) break;
        st = i;
        while (i < n && !(t[i] == ' ' || t[i] == '\t' || t[i] == ',' || t[i] == '(' || t[i] == ')' || t[i] == '\r')) i++;
        if (c == k) return -1;
        if (!sio__parse_double(t + st, i - st, &out[c])) return -1;
        c++;
    }
    return c;
}
static int sio__truthy(const char *t, size_t n) { return (n >= 1 && (t[0] == 'T' || t[0] == 't' || t[0] == '1')); }
/* convert payload to voxels: decompress if needed */
static sio_result sio__vh_decode(sio_volume *v, const sio__vh *h, const unsigned char *p, size_t n, size_t base, sio_error *err)
{
    size_t nvox, need, sz; sio_result e;
    if (h->ty < 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "no element type in the header");
    sz = sio__tsize[h->ty];
    if (h->dims[0] == 0 || h->dims[1] == 0 || h->dims[2] == 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "zero volume dimension");
    if (h->dims[0] > SIO_MAX_ELEMENTS || h->dims[1] > SIO_MAX_ELEMENTS / h->dims[0] || h->dims[2] > SIO_MAX_ELEMENTS / (h->dims[0] * h->dims[1]))
        return sio__fail(err, SIO_ERR_LIMIT, 0, 0, "volume exceeds the limit of %lu voxels", (unsigned long)SIO_MAX_ELEMENTS);
    nvox = h->dims[0] * h->dims[1] * h->dims[2];
    need = nvox * sz;
    if (h->enc == 0) {
        size_t off = h->skip < 0 ? (n >= need ? n - need : 0) : (size_t)h->skip;
        if (off > n) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + n, "header skip beyond the data");
        return sio__vol_fill(v, h->dims[0], h->dims[1], h->dims[2], p + off, n - off, h->ty, h->be, 1, 0, base + off, err);
    }
    if (h->enc == 1) {
        unsigned char *raw; size_t got = 0, off = h->skip > 0 ? (size_t)h->skip : 0;
        if (off > n) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + n, "byte skip beyond the data");
        if (need / 1032 > n - off + 64)   /* deflate expands at most ~1032:1 (RFC 1951 length 258 per 2 bits) */
            return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + n, "%lu compressed bytes cannot hold %lu voxel bytes", (unsigned long)(n - off), (unsigned long)need);
        raw = (unsigned char *)sio__alloc(&v->alloc, need);
        if (!raw) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory for %lu bytes", (unsigned long)need);
        e = sio_inflate(raw, need, &got, p + off, n - off, SIO_INFLATE_AUTO, NULL, err);
        if (!e && got != need) e = sio__fail(err, SIO_ERR_TRUNCATED, 0, base + n, "compressed data holds %lu bytes, %lu needed", (unsigned long)got, (unsigned long)need);
        if (e == SIO_ERR_CAPACITY) e = sio__fail(err, SIO_ERR_MALFORMED, 0, base, "compressed data larger than the volume");
        if (!e) e = sio__vol_fill(v, h->dims[0], h->dims[1], h->dims[2], raw, need, h->ty, h->be, 1, 0, 0, err);
        sio__dealloc(&v->alloc, raw);
        return e;
    }
    {   /* ASCII values */
        sio__rd rr; size_t i;
        rr.s = p; rr.n = n; rr.pos = 0; rr.line = 1; rr.err = err; rr.bin = 0; rr.al = &v->alloc;
        if (nvox > n / 2 + 1) return sio__fail(err, SIO_ERR_TRUNCATED, 0, base + n, "%lu ASCII voxels cannot fit in %lu bytes", (unsigned long)nvox, (unsigned long)n);
        v->data = (float *)sio__alloc(&v->alloc, nvox * sizeof(float));
        if (!v->data) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory");
        for (i = 0; i < nvox; i++) {
            double x; float f;
            if ((e = sio__rd_double(&rr, &x, "a voxel value"))) { sio__dealloc(&v->alloc, v->data); v->data = NULL; return e; }
            f = (float)x;
            if (!(f - f == 0)) { sio__dealloc(&v->alloc, v->data); v->data = NULL; return sio__fail(err, SIO_ERR_NONFINITE, 0, 0, "voxel %lu is not finite", (unsigned long)i); }
            v->data[i] = f;
        }
        v->nx = h->dims[0]; v->ny = h->dims[1]; v->nz = h->dims[2];
        return SIO_OK;
    }
}
static void sio__vh_geometry(sio_volume *v, const sio__vh *h)
{
    int i;
    for (i = 0; i < 3; i++) { v->spacing[i] = h->spacing[i]; v->origin[i] = h->origin[i]; }
    for (i = 0; i < 9; i++) v->direction[i] = h->dir[i];
    sio__vol_world(v, h->native);
}

/* ---- MetaImage */
static int sio__met_type(const char *t, size_t n)
{
    if (sio__ieq(t, n, "MET_UCHAR")) return SIO__U8;
    if (sio__ieq(t, n, "MET_CHAR")) return SIO__I8;
    if (sio__ieq(t, n, "MET_SHORT")) return SIO__I16;
    if (sio__ieq(t, n, "MET_USHORT")) return SIO__U16;
    if (sio__ieq(t, n, "MET_INT") || sio__ieq(t, n, "MET_LONG")) return SIO__I32;
    if (sio__ieq(t, n, "MET_UINT") || sio__ieq(t, n, "MET_ULONG")) return SIO__U32;
    if (sio__ieq(t, n, "MET_LONG_LONG")) return SIO__I64;
    if (sio__ieq(t, n, "MET_ULONG_LONG")) return SIO__U64;
    if (sio__ieq(t, n, "MET_FLOAT")) return SIO__F32;
    if (sio__ieq(t, n, "MET_DOUBLE")) return SIO__F64;
    return -1;
}
static sio_result sio__parse_mha(sio__vh *h, const unsigned char *s, size_t n, sio_error *err)
{
    size_t pos = 0, line = 1; int have_spacing = 0;
    sio__vh_init(h);
    h->native = 1;   /* ITK writes MetaImage in LPS */
    while (pos < n) {
        size_t ls = pos, le, ke, vs, ve; const char *key, *val; double num[9]; int c;
        while (pos < n && s[pos] != '\n') pos++;
        le = pos; if (pos < n) pos++;
        ke = ls; while (ke < le && s[ke] != '=') ke++;
        if (ke == le) {
            size_t q = ls; while (q < le && sio__isspace(s[q])) q++;
            if (q == le) { line++; continue; }
            if (le == n) return sio__fail(err, SIO_ERR_TRUNCATED, line, 0, "MetaImage header ends inside a line");
            return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "MetaImage line without '='");
        }
        vs = ke + 1; ve = le;
        while (vs < ve && sio__isspace(s[vs])) vs++;
        while (ve > vs && sio__isspace(s[ve - 1])) ve--;
        while (ke > ls && sio__isspace(s[ke - 1])) ke--;
        while (ls < ke && sio__isspace(s[ls])) ls++;
        key = (const char *)s + ls; val = (const char *)s + vs;
#define SIO__K(name) sio__ieq(key, ke - ls, name)
        if (SIO__K("NDims")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || (num[0] != 2 && num[0] != 3)) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "NDims must be 2 or 3");
            h->ndim = (int)num[0];
        } else if (SIO__K("DimSize")) {
            int i;
            c = sio__numbers(val, ve - vs, num, 3);
            if (c < 2) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad DimSize");
            for (i = 0; i < c; i++) { if (!(num[i] >= 1) || num[i] > (double)SIO_MAX_ELEMENTS || num[i] != floor(num[i])) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad DimSize"); h->dims[i] = (size_t)num[i]; }
        } else if (SIO__K("ElementSpacing") || (SIO__K("ElementSize") && !have_spacing)) {
            int i;
            c = sio__numbers(val, ve - vs, num, 3);
            if (c < 2) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad element spacing");
            for (i = 0; i < c; i++) { if (!(num[i] > 0) || !(num[i] - num[i] == 0)) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad element spacing"); h->spacing[i] = num[i]; }
            have_spacing = SIO__K("ElementSpacing");
        } else if (SIO__K("Offset") || SIO__K("Origin") || SIO__K("Position")) {
            int i;
            c = sio__numbers(val, ve - vs, num, 3);
            if (c < 2) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad Offset");
            for (i = 0; i < c; i++) { if (!(num[i] - num[i] == 0)) return sio__fail(err, SIO_ERR_NONFINITE, line, 0, "non-finite Offset"); h->origin[i] = num[i]; }
        } else if (SIO__K("TransformMatrix") || SIO__K("Rotation") || SIO__K("Orientation")) {
            int i, j;
            c = sio__numbers(val, ve - vs, num, 9);
            if (c == 4) { /* 2-D */ h->dir[0] = num[0]; h->dir[3] = num[1]; h->dir[1] = num[2]; h->dir[4] = num[3]; }
            else if (c == 9) { for (j = 0; j < 3; j++) for (i = 0; i < 3; i++) h->dir[3 * i + j] = num[3 * j + i]; } /* axis j = values 3j..3j+2 */
            else return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "TransformMatrix needs 9 values");
            for (j = 0; j < 3; j++) {
                double l = sqrt(h->dir[j] * h->dir[j] + h->dir[3 + j] * h->dir[3 + j] + h->dir[6 + j] * h->dir[6 + j]);
                if (!(l > 1e-6) || !(l - l == 0)) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "degenerate TransformMatrix");
                for (i = 0; i < 3; i++) h->dir[3 * i + j] /= l;
            }
        } else if (SIO__K("ElementType")) {
            h->ty = sio__met_type(val, ve - vs);
            if (h->ty < 0) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "ElementType '%.*s' is not supported", (int)(ve - vs > 40 ? 40 : ve - vs), val);
        } else if (SIO__K("ElementByteOrderMSB") || SIO__K("BinaryDataByteOrderMSB")) {
            h->be = sio__truthy(val, ve - vs);
        } else if (SIO__K("CompressedData")) {
            h->enc = sio__truthy(val, ve - vs) ? 1 : 0;
        } else if (SIO__K("CompressedDataSize")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || !(num[0] >= 0)) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad CompressedDataSize");
            h->csize = num[0] < 1e18 ? (size_t)num[0] : 0;
        } else if (SIO__K("ElementNumberOfChannels")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || num[0] != 1) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "only one channel per voxel is supported");
        } else if (SIO__K("BinaryData")) {
            if (!sio__truthy(val, ve - vs)) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "ASCII MetaImage data is not supported");
        } else if (SIO__K("HeaderSize")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || num[0] < -1 || num[0] > 1e15) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad HeaderSize");
            h->skip = (long long)num[0];
        } else if (SIO__K("ObjectType")) {
            if (!sio__ieq(val, ve - vs, "Image")) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "ObjectType must be Image");
        } else if (SIO__K("ElementDataFile")) {
            if (sio__ieq(val, ve - vs, "LOCAL")) { h->file[0] = 0; h->data_off = pos; }
            else if (sio__ieq(val, ve - vs, "LIST") || memchr(val, '%', ve - vs)) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "ElementDataFile LIST or pattern is not supported");
            else {
                if (ve - vs == 0 || ve - vs >= sizeof h->file) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad ElementDataFile");
                memcpy(h->file, val, ve - vs); h->file[ve - vs] = 0;
            }
            if (h->ndim == 2) h->dims[2] = 1;
            if (h->ndim == 0) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "NDims missing");
            return SIO_OK;
        }
#undef SIO__K
        line++;
    }
    return sio__fail(err, SIO_ERR_TRUNCATED, line, 0, "MetaImage header has no ElementDataFile");
}

/* ---- NRRD (teem.sourceforge.net/nrrd/format.html) */
static int sio__nrrd_type(const char *t, size_t n)
{
    static const char *const names[][6] = {
        {"uchar", "unsigned char", "uint8", "uint8_t", "", ""}, {"signed char", "int8", "int8_t", "char", "", ""},
        {"short", "short int", "signed short", "signed short int", "int16", "int16_t"},
        {"ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t", ""},
        {"int", "signed int", "int32", "int32_t", "", ""}, {"uint", "unsigned int", "uint32", "uint32_t", "", ""},
        {"longlong", "long long", "long long int", "int64", "int64_t", "signed long long"},
        {"ulonglong", "unsigned long long", "unsigned long long int", "uint64", "uint64_t", ""},
        {"float", "", "", "", "", ""}, {"double", "", "", "", "", ""}};
    static const int ty[10] = {SIO__U8, SIO__I8, SIO__I16, SIO__U16, SIO__I32, SIO__U32, SIO__I64, SIO__U64, SIO__F32, SIO__F64};
    int i, j;
    for (i = 0; i < 10; i++) for (j = 0; j < 6; j++) if (names[i][j][0] && sio__ieq(t, n, names[i][j])) return ty[i];
    return -1;
}
static sio_result sio__parse_nrrd(sio__vh *h, const unsigned char *s, size_t n, sio_error *err)
{
    size_t pos = 0, line = 1; int have_enc = 0, have_endian = 0;
    sio__vh_init(h);
    h->native = 0;
    if (n < 8 || memcmp(s, "NRRD000", 7) != 0) return sio__fail(err, SIO_ERR_MALFORMED, 1, 0, "missing NRRD000x magic");
    while (pos < n && s[pos] != '\n') pos++;
    if (pos >= n) return sio__fail(err, SIO_ERR_TRUNCATED, 1, 0, "NRRD header ends after the magic");
    pos++; line++;
    for (;;) {
        size_t ls = pos, le, ke, vs, ve; const char *key, *val; double num[9]; int c;
        if (pos >= n) return sio__fail(err, SIO_ERR_TRUNCATED, line, 0, "NRRD header not terminated by a blank line");
        while (pos < n && s[pos] != '\n') pos++;
        le = pos; if (pos < n) pos++;
        if (le > ls && s[le - 1] == '\r') le--;
        if (le == ls) {   /* blank line: end of header */
            if (pos > n || (pos == n && s[n - 1] != '\n')) return sio__fail(err, SIO_ERR_TRUNCATED, line, 0, "NRRD header not terminated");
            h->data_off = pos;
            break;
        }
        if (s[ls] == '#') { line++; continue; }
        ke = ls; while (ke + 1 < le && !(s[ke] == ':' && (s[ke + 1] == ' ' || s[ke + 1] == '='))) ke++;
        if (ke + 1 >= le) {
            if (ke < le && s[ke] == ':') { /* "key:" with empty value */ }
            else return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "NRRD line without 'field: value'");
        }
        if (ke + 1 < le && s[ke + 1] == '=') { line++; continue; }   /* key:=value */
        vs = ke + 1; ve = le;
        while (vs < ve && (s[vs] == ' ' || s[vs] == '\t')) vs++;
        while (ve > vs && sio__isspace(s[ve - 1])) ve--;
        key = (const char *)s + ls; val = (const char *)s + vs;
#define SIO__K(name) sio__ieq(key, ke - ls, name)
        if (SIO__K("type")) {
            h->ty = sio__nrrd_type(val, ve - vs);
            if (h->ty < 0) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "NRRD type '%.*s' is not supported", (int)(ve - vs > 40 ? 40 : ve - vs), val);
        } else if (SIO__K("dimension")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || (num[0] != 2 && num[0] != 3)) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "NRRD dimension must be 2 or 3");
            h->ndim = (int)num[0];
        } else if (SIO__K("sizes")) {
            int i;
            c = sio__numbers(val, ve - vs, num, 3);
            if (c < 2 || (h->ndim && c != h->ndim)) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad sizes");
            for (i = 0; i < c; i++) { if (!(num[i] >= 1) || num[i] > (double)SIO_MAX_ELEMENTS || num[i] != floor(num[i])) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad sizes"); h->dims[i] = (size_t)num[i]; }
        } else if (SIO__K("endian")) {
            if (sio__ieq(val, ve - vs, "big")) h->be = 1; else if (sio__ieq(val, ve - vs, "little")) h->be = 0;
            else return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad endian");
            have_endian = 1;
        } else if (SIO__K("encoding")) {
            if (sio__ieq(val, ve - vs, "raw")) h->enc = 0;
            else if (sio__ieq(val, ve - vs, "gzip") || sio__ieq(val, ve - vs, "gz")) h->enc = 1;
            else if (sio__ieq(val, ve - vs, "ascii") || sio__ieq(val, ve - vs, "text") || sio__ieq(val, ve - vs, "txt")) h->enc = 2;
            else return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "NRRD encoding '%.*s' is not supported", (int)(ve - vs > 40 ? 40 : ve - vs), val);
            have_enc = 1;
        } else if (SIO__K("space")) {
            if (sio__ieq(val, ve - vs, "right-anterior-superior") || sio__ieq(val, ve - vs, "RAS")) h->native = 0;
            else if (sio__ieq(val, ve - vs, "left-posterior-superior") || sio__ieq(val, ve - vs, "LPS")) h->native = 1;
            else if (sio__ieq(val, ve - vs, "left-anterior-superior") || sio__ieq(val, ve - vs, "LAS")) h->native = 2;
            else h->native = 0;   /* scanner-xyz, 3D-right-handed, ...: kept as stored */
            h->have_space = 1;
        } else if (SIO__K("space dimension")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || num[0] != 3) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "space dimension must be 3");
            h->have_space = 1;
        } else if (SIO__K("space directions")) {
            int i, j;
            c = sio__numbers(val, ve - vs, num, 9);
            if (c != 9) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "space directions needs three 3-vectors");
            for (j = 0; j < 3; j++) {
                double l = sqrt(num[3 * j] * num[3 * j] + num[3 * j + 1] * num[3 * j + 1] + num[3 * j + 2] * num[3 * j + 2]);
                if (!(l > 0) || !(l - l == 0)) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "degenerate space direction %d", j);
                h->spacing[j] = l;
                for (i = 0; i < 3; i++) h->dir[3 * i + j] = num[3 * j + i] / l;
            }
            h->have_dir = 1;
        } else if (SIO__K("space origin")) {
            int i;
            if (sio__numbers(val, ve - vs, num, 3) != 3) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "space origin needs 3 values");
            for (i = 0; i < 3; i++) { if (!(num[i] - num[i] == 0)) return sio__fail(err, SIO_ERR_NONFINITE, line, 0, "non-finite space origin"); h->origin[i] = num[i]; }
        } else if (SIO__K("spacings")) {
            int i;
            c = sio__numbers(val, ve - vs, num, 3);
            if (c < 2) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad spacings");
            if (!h->have_dir) for (i = 0; i < c; i++) { if (!(num[i] > 0)) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad spacings"); h->spacing[i] = num[i]; }
        } else if (SIO__K("data file") || SIO__K("datafile")) {
            if (sio__ieq(val, 4 < ve - vs ? 4 : ve - vs, "LIST") || memchr(val, '%', ve - vs) || memchr(val, ' ', ve - vs)) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "multi-file NRRD data is not supported");
            if (ve - vs == 0 || ve - vs >= sizeof h->file) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad data file");
            memcpy(h->file, val, ve - vs); h->file[ve - vs] = 0;
        } else if (SIO__K("byte skip")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || num[0] < -1 || num[0] > 1e15) return sio__fail(err, SIO_ERR_MALFORMED, line, 0, "bad byte skip");
            h->skip = (long long)num[0];
        } else if (SIO__K("line skip") || SIO__K("lineskip")) {
            if (sio__numbers(val, ve - vs, num, 1) != 1 || num[0] != 0) return sio__fail(err, SIO_ERR_UNSUPPORTED, line, 0, "line skip is not supported");
        }
#undef SIO__K
        line++;
    }
    if (!h->ndim) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "NRRD header lacks dimension");
    if (!have_enc) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "NRRD header lacks encoding");
    if (h->ty < 0) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "NRRD header lacks type");
    if (h->enc == 1 && h->skip < 0) return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 0, "byte skip -1 with gzip");
    if (!have_endian && sio__tsize[h->ty] > 1 && h->enc != 2) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "NRRD header lacks endian");
    return SIO_OK;
}

static sio_result sio__read_volume(sio_volume *v, const unsigned char *s, size_t n, int depth, const char *dir, sio_error *err);

SHAPE_IO_DEF sio_result sio_read_volume_mem_ex(sio_volume *v, const void *data, size_t size, sio_error *err,
                                               const sio_allocator *a)
{
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!v || (!data && size)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_read_volume_mem: NULL argument");
    memset(v, 0, sizeof *v);
    if (a) v->alloc = *a;
    return sio__read_volume(v, (const unsigned char *)data, size, 0, NULL, err);
}

/* ---- NIfTI writer */
static void sio__quatern(const double *Rin, double q[4], double *qfac)
{   /* rotation (columns = axes) to quaternion b c d (nifti1_io's mat44_to_quatern approach) */
    double R[9], a, b, c, d, det; int i;
    for (i = 0; i < 9; i++) R[i] = Rin[i];
    det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) + R[2] * (R[3] * R[7] - R[4] * R[6]);
    *qfac = 1;
    if (det < 0) { *qfac = -1; R[2] = -R[2]; R[5] = -R[5]; R[8] = -R[8]; }
    a = R[0] + R[4] + R[8] + 1;
    if (a > 0.5) { a = 0.5 * sqrt(a); b = 0.25 * (R[7] - R[5]) / a; c = 0.25 * (R[2] - R[6]) / a; d = 0.25 * (R[3] - R[1]) / a; }
    else {
        double xd = 1 + R[0] - (R[4] + R[8]), yd = 1 + R[4] - (R[0] + R[8]), zd = 1 + R[8] - (R[0] + R[4]);
        if (xd > 1) { b = 0.5 * sqrt(xd); c = 0.25 * (R[1] + R[3]) / b; d = 0.25 * (R[2] + R[6]) / b; a = 0.25 * (R[7] - R[5]) / b; }
        else if (yd > 1) { c = 0.5 * sqrt(yd); b = 0.25 * (R[1] + R[3]) / c; d = 0.25 * (R[5] + R[7]) / c; a = 0.25 * (R[2] - R[6]) / c; }
        else { d = 0.5 * sqrt(zd); b = 0.25 * (R[2] + R[6]) / d; c = 0.25 * (R[5] + R[7]) / d; a = 0.25 * (R[3] - R[1]) / d; }
        if (a < 0) { b = -b; c = -c; d = -d; a = -a; }
    }
    q[0] = a; q[1] = b; q[2] = c; q[3] = d;
}
static void sio__put16(unsigned char *p, int x) { p[0] = (unsigned char)(x & 255); p[1] = (unsigned char)((x >> 8) & 255); }

SHAPE_IO_DEF sio_result sio_write_nifti_mem_ex(void **out, size_t *out_size, const sio_volume *v, int datatype_code, int gzip,
                                               sio_error *err, const sio_allocator *a)
{
    unsigned char *f; size_t nvox, bpv, total, i; int ty; double q[4], qfac, dir[9], org[3]; sio_result e = SIO_OK;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!out || !out_size || !v || !v->data) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_write_nifti_mem: NULL argument");
    *out = NULL; *out_size = 0;
    if (datatype_code != 2 && datatype_code != 4 && datatype_code != 16) return sio__fail(err, SIO_ERR_ARG, 0, 0, "datatype %d: use 2 (uint8), 4 (int16) or 16 (float32)", datatype_code);
    if (v->nx == 0 || v->ny == 0 || v->nz == 0 || v->nx > 32767 || v->ny > 32767 || v->nz > 32767) return sio__fail(err, SIO_ERR_ARG, 0, 0, "volume dimensions must be in 1..32767");
    if (v->ny > SIO_MAX_ELEMENTS / v->nx || v->nz > SIO_MAX_ELEMENTS / (v->nx * v->ny)) return sio__fail(err, SIO_ERR_LIMIT, 0, 0, "volume exceeds the limit of %lu voxels", (unsigned long)SIO_MAX_ELEMENTS);
    for (i = 0; i < 3; i++) if (!(v->spacing[i] > 0) || !(v->spacing[i] - v->spacing[i] == 0) || !(v->origin[i] - v->origin[i] == 0)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "bad spacing or origin");
    ty = sio__nii_type(datatype_code); bpv = sio__tsize[ty];
    nvox = v->nx * v->ny * v->nz;
    for (i = 0; i < 9; i++) dir[i] = v->direction[i];
    for (i = 0; i < 3; i++) org[i] = v->origin[i];
    {   /* back to RAS (NIfTI) from the output convention */
#ifdef SIO_WORLD_LPS
        for (i = 0; i < 6; i++) dir[i] = -dir[i];
        org[0] = -org[0]; org[1] = -org[1];
#endif
    }
    for (i = 0; i < 3; i++) {   /* direction must be orthonormal for the qform */
        size_t j; double d = 0;
        for (j = 0; j < 3; j++) d += dir[3 * j + i] * dir[3 * j + i];
        if (!(fabs(d - 1) < 1e-4)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "direction column %lu is not a unit vector", (unsigned long)i);
    }
    total = 352 + nvox * bpv;
    f = (unsigned char *)sio__alloc(a, total);
    if (!f) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory");
    memset(f, 0, 352);
    sio__put_u32(f, 348, 0);
    {
        int dims[8]; dims[0] = 3; dims[1] = (int)v->nx; dims[2] = (int)v->ny; dims[3] = (int)v->nz; dims[4] = dims[5] = dims[6] = dims[7] = 1;
        for (i = 0; i < 8; i++) sio__put16(f + 40 + 2 * i, dims[i]);
    }
    sio__put16(f + 70, datatype_code); sio__put16(f + 72, (int)(8 * bpv));
    sio__quatern(dir, q, &qfac);
    sio__put_f32(f + 76, (float)qfac, 0);
    for (i = 0; i < 3; i++) sio__put_f32(f + 80 + 4 * i, (float)v->spacing[i], 0);
    for (i = 4; i < 8; i++) sio__put_f32(f + 76 + 4 * i, 1.0f, 0);
    sio__put_f32(f + 108, 352.0f, 0);
    sio__put_f32(f + 112, 1.0f, 0);                 /* scl_slope */
    f[123] = 10;                                    /* xyzt_units: mm, s */
    memcpy(f + 148, "shapekit", 8);                 /* descrip */
    sio__put16(f + 252, 1); sio__put16(f + 254, 1); /* qform_code, sform_code: scanner */
    for (i = 0; i < 3; i++) sio__put_f32(f + 256 + 4 * i, (float)q[i + 1], 0);
    for (i = 0; i < 3; i++) sio__put_f32(f + 268 + 4 * i, (float)org[i], 0);
    for (i = 0; i < 3; i++) {
        size_t j;
        for (j = 0; j < 3; j++) sio__put_f32(f + 280 + 16 * i + 4 * j, (float)(dir[3 * i + j] * v->spacing[j]), 0);
        sio__put_f32(f + 280 + 16 * i + 12, (float)org[i], 0);
    }
    memcpy(f + 344, "n+1", 4);
    for (i = 0; i < nvox && !e; i++) {
        double x = v->data[i]; unsigned char *p = f + 352 + i * bpv;
        if (!(x - x == 0)) e = sio__fail(err, SIO_ERR_NONFINITE, 0, 0, "voxel %lu is not finite", (unsigned long)i);
        else if (datatype_code == 16) sio__put_f32(p, (float)x, 0);
        else if (x != floor(x) || (datatype_code == 2 && (x < 0 || x > 255)) || (datatype_code == 4 && (x < -32768 || x > 32767)))
            e = sio__fail(err, SIO_ERR_RANGE, 0, 0, "voxel %lu = %g is not representable in datatype %d", (unsigned long)i, x, datatype_code);
        else if (datatype_code == 2) p[0] = (unsigned char)x;
        else sio__put16(p, (int)x);
    }
    if (e) { sio__dealloc(a, f); return e; }
    if (gzip) {
        void *z; size_t zn;
        e = sio_gzip_mem_ex(&z, &zn, f, total, err, a);
        sio__dealloc(a, f);
        if (e) return e;
        *out = z; *out_size = zn;
        return SIO_OK;
    }
    *out = f; *out_size = total;
    return SIO_OK;
}

#ifndef SIO_NO_STDIO
static sio_result sio__read_all(const char *path, unsigned char **data, size_t *size, sio_error *err, const sio_allocator *a);
#endif
static sio_result sio__vh_payload(sio_volume *v, const sio__vh *h, const unsigned char *s, size_t n, const char *dir, sio_error *err)
{
    sio_result e;
    if (!h->file[0]) {
        if (h->data_off > n) return sio__fail(err, SIO_ERR_TRUNCATED, 0, n, "no data after the header");
        e = sio__vh_decode(v, h, s + h->data_off, n - h->data_off, h->data_off, err);
    } else {
#ifndef SIO_NO_STDIO
        char *p; unsigned char *d = NULL; size_t dn = 0, dl, fl = strlen(h->file);
        if (!dir) return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 0, "detached data file '%.100s': use sio_read_volume_file", h->file);
        dl = strlen(dir);
        p = (char *)sio__alloc(&v->alloc, dl + fl + 2);
        if (!p) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory");
        if (h->file[0] == '/' || dl == 0) memcpy(p, h->file, fl + 1);
        else { memcpy(p, dir, dl); p[dl] = '/'; memcpy(p + dl + 1, h->file, fl + 1); }
        e = sio__read_all(p, &d, &dn, err, &v->alloc);
        sio__dealloc(&v->alloc, p);
        if (e) return e;
        e = sio__vh_decode(v, h, d, dn, 0, err);
        sio__dealloc(&v->alloc, d);
#else
        (void)dir;
        return sio__fail(err, SIO_ERR_UNSUPPORTED, 0, 0, "detached data file '%.100s' needs stdio", h->file);
#endif
    }
    if (!e) sio__vh_geometry(v, h);
    return e;
}
static int sio__looks_mha(const unsigned char *s, size_t n)
{
    static const char *const keys[] = {"ObjectType", "NDims", "Comment", "ObjectSubType", "TransformType", "DimSize", NULL};
    size_t i = 0; int k;
    while (i < n && sio__isspace(s[i])) i++;
    for (k = 0; keys[k]; k++) {
        size_t l = strlen(keys[k]);
        if (n - i >= l && sio__ieq((const char *)s + i, l, keys[k])) return 1;
    }
    return 0;
}
static sio_result sio__read_volume(sio_volume *v, const unsigned char *s, size_t n, int depth, const char *dir, sio_error *err)
{
    sio__vh h; sio_result e;
    if (n >= 2 && s[0] == 0x1f && s[1] == 0x8b) {
        size_t isz, got = 0; unsigned char *raw;
        if (depth) return sio__fail(err, SIO_ERR_MALFORMED, 0, 0, "gzip inside gzip");
        if (n < 18) return sio__fail(err, SIO_ERR_TRUNCATED, 0, n, "gzip stream shorter than its header and trailer");
        isz = (size_t)s[n - 4] | ((size_t)s[n - 3] << 8) | ((size_t)s[n - 2] << 16) | ((size_t)s[n - 1] << 24);
        if (isz / 1032 > n) return sio__fail(err, SIO_ERR_MALFORMED, 0, n - 4, "gzip ISIZE %lu impossible for %lu compressed bytes", (unsigned long)isz, (unsigned long)n);
        if (isz / 8 > SIO_MAX_ELEMENTS + 4096) return sio__fail(err, SIO_ERR_LIMIT, 0, n - 4, "gzip ISIZE %lu above the limit", (unsigned long)isz);
        raw = (unsigned char *)sio__alloc(&v->alloc, isz);
        if (!raw) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory for %lu inflated bytes", (unsigned long)isz);
        e = sio_inflate(raw, isz, &got, s, n, SIO_INFLATE_GZIP, NULL, err);
        if (e == SIO_ERR_CAPACITY) e = sio__fail(err, SIO_ERR_CHECKSUM, 0, n - 4, "gzip data longer than its ISIZE");
        if (!e) e = sio__read_volume(v, raw, got, depth + 1, dir, err);
        sio__dealloc(&v->alloc, raw);
        return e;
    }
    if (n >= 4 && (sio__get(s, SIO__I32, 0) == 348 || sio__get(s, SIO__I32, 1) == 348)) return sio__read_nifti(v, s, n, err);
    if (n >= 7 && memcmp(s, "NRRD000", 7) == 0) {
        if ((e = sio__parse_nrrd(&h, s, n, err))) return e;
        return sio__vh_payload(v, &h, s, n, dir, err);
    }
    if (sio__looks_mha(s, n)) {
        if ((e = sio__parse_mha(&h, s, n, err))) return e;
        return sio__vh_payload(v, &h, s, n, dir, err);
    }
    return sio__fail(err, SIO_ERR_FORMAT, 0, 0, "volume format not recognised (NIfTI-1, MetaImage, NRRD)");
}

/* ---------------------------------------------------------------- files */
#ifndef SIO_NO_STDIO
/* The file's bytes (NUL-terminated) into *buf (room *cap; a larger one replaces it when the file
   needs more, *buf NULL: a new one), in one fread. */
static sio_result sio__read_into(const char *path, unsigned char **buf, size_t *cap, size_t *size, sio_error *err, const sio_allocator *a)
{
    FILE *f; long len;
    *size = 0;
    if (!path) return sio__fail(err, SIO_ERR_ARG, 0, 0, "NULL path");
    f = fopen(path, "rb");
    if (!f) return sio__fail(err, SIO_ERR_IO, 0, 0, "cannot open for reading");
    if (fseek(f, 0, SEEK_END) != 0 || (len = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) { fclose(f); return sio__fail(err, SIO_ERR_IO, 0, 0, "cannot find the size"); }
    if ((unsigned long)len / 64 > (unsigned long)SIO_MAX_ELEMENTS) { fclose(f); return sio__fail(err, SIO_ERR_LIMIT, 0, 0, "too large, or not a regular file (a directory?)"); }
    if (!*buf || *cap < (size_t)len + 1) {
        unsigned char *d = (unsigned char *)sio__alloc(a, (size_t)len + 1);
        if (!d) { fclose(f); return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory reading the file"); }
        sio__dealloc(a, *buf);
        *buf = d; *cap = (size_t)len + 1;
    }
    if (len && fread(*buf, 1, (size_t)len, f) != (size_t)len) { fclose(f); return sio__fail(err, SIO_ERR_IO, 0, 0, "cannot read"); }
    fclose(f);
    (*buf)[len] = 0;
    *size = (size_t)len;
    return SIO_OK;
}
static sio_result sio__read_all(const char *path, unsigned char **data, size_t *size, sio_error *err, const sio_allocator *a)
{
    size_t cap = 0; sio_result e;
    *data = NULL;
    e = sio__read_into(path, data, &cap, size, err, a);
    if (e) { sio__dealloc(a, *data); *data = NULL; }
    return e;
}
/* Write path atomically: path.tmp.<n> then rename over path. */
static sio_result sio__write_atomic(const char *path, const void *data, size_t size, sio_error *err, const sio_allocator *a)
{
    size_t pl; char *tmp; FILE *f = NULL; unsigned k; int ok;
    uintptr_t salt = (uintptr_t)(const void *)&pl ^ ((uintptr_t)data >> 4);
    if (!path) return sio__fail(err, SIO_ERR_ARG, 0, 0, "NULL path");
    pl = strlen(path);
    tmp = (char *)sio__alloc(a, pl + 48);
    if (!tmp) return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory");
    for (k = 0; k < 100; k++) {   /* a name nobody else is using */
        FILE *probe;
        snprintf(tmp, pl + 48, "%s.tmp.%lx.%u", path, (unsigned long)(salt & 0xFFFFFFFFu), k);
        probe = fopen(tmp, "rb");
        if (probe) { fclose(probe); continue; }
        f = fopen(tmp, "wb");
        if (f) break;
    }
    if (!f) { sio_result r = sio__fail(err, SIO_ERR_IO, 0, 0, "cannot create a temporary file in its directory"); sio__dealloc(a, tmp); return r; }
    ok = (size == 0 || fwrite(data, 1, size, f) == size);
    ok &= fflush(f) == 0;
    ok &= fclose(f) == 0;
#ifdef _WIN32
    if (ok) remove(path);   /* rename does not replace on Windows */
#endif
    if (!ok || rename(tmp, path) != 0) {
        sio_result r = sio__fail(err, SIO_ERR_IO, 0, 0, "cannot write");
        remove(tmp); sio__dealloc(a, tmp);
        return r;
    }
    sio__dealloc(a, tmp);
    return SIO_OK;
}
SHAPE_IO_DEF sio_result sio_read_mesh_file_ex(sio_mesh *m, const char *path, sio_error *err, const sio_allocator *a)
{
    unsigned char *d; size_t n; sio_result e; sio_format f;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!m) return sio__fail(err, SIO_ERR_ARG, 0, 0, "NULL mesh");
    memset(m, 0, sizeof *m);
    if ((e = sio__read_all(path, &d, &n, err, a))) return e;
    f = sio__detect_mesh(d, n);
    if (f == SIO_AUTO) f = sio_format_from_path(path);
    e = sio_read_mesh_mem_ex(m, d, n, f, err, a);
    sio__dealloc(a, d);
    return e;   /* err->msg does not repeat the path: the caller has it (0.2.1) */
}
SHAPE_IO_DEF sio_result sio_read_points_file(sio_reader *rd, const char *path, sio_real *v, size_t cap, size_t *nv,
                                             sio_error *err)
{
    sio_reader tmp; sio_result e; size_t n; sio_format f; const sio_allocator *a;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!nv || (!v && cap)) return sio__fail(err, SIO_ERR_ARG, 0, 0, "sio_read_points_file: NULL argument");
    *nv = 0;
    if (!rd) { memset(&tmp, 0, sizeof tmp); rd = &tmp; }
    a = &rd->alloc;
    if ((e = sio__read_into(path, &rd->buf, &rd->cap, &n, err, a)) == SIO_OK) {
        f = sio__detect_mesh(rd->buf, n);
        if (f == SIO_AUTO) f = sio_format_from_path(path);
        e = sio_read_points_mem_ex(v, cap, nv, rd->buf, n, f, err, a);
    }
    if (rd == &tmp) sio_reader_free(&tmp);
    return e;
}
SHAPE_IO_DEF void sio_reader_free(sio_reader *rd)
{
    if (!rd) return;
    sio__dealloc(&rd->alloc, rd->buf);
    rd->buf = NULL; rd->cap = 0;
}
SHAPE_IO_DEF sio_result sio_write_mesh_file_ex(const char *path, const sio_mesh *m, sio_format fmt, sio_error *err,
                                               const sio_allocator *a)
{
    void *d; size_t n; sio_result e;
    if (fmt == SIO_AUTO) fmt = sio_format_from_path(path);
    if (fmt == SIO_AUTO) return sio__fail(err, SIO_ERR_ARG, 0, 0, "no mesh format for '%.200s' (use .vtk .ply .stl .obj .off)", path ? path : "(null)");
    if ((e = sio_write_mesh_mem_ex(&d, &n, m, fmt, err, a))) return e;
    e = sio__write_atomic(path, d, n, err, a);
    sio__dealloc(a, d);
    return e;
}
SHAPE_IO_DEF sio_result sio_read_volume_file_ex(sio_volume *v, const char *path, sio_error *err, const sio_allocator *a)
{
    unsigned char *d; size_t n, dl; sio_result e; char *dir; const char *slash;
    if (err) { err->msg[0] = 0; err->line = 0; err->offset = 0; }
    if (!v) return sio__fail(err, SIO_ERR_ARG, 0, 0, "NULL volume");
    memset(v, 0, sizeof *v);
    if (a) v->alloc = *a;
    if ((e = sio__read_all(path, &d, &n, err, a))) return e;
    slash = strrchr(path, '/');
#ifdef _WIN32
    if (strrchr(path, '\\') > slash) slash = strrchr(path, '\\');
#endif
    dl = slash ? (size_t)(slash - path) : 0;
    dir = (char *)sio__alloc(a, dl + 2);
    if (!dir) { sio__dealloc(a, d); return sio__fail(err, SIO_ERR_NOMEM, 0, 0, "out of memory"); }
    if (slash) { memcpy(dir, path, dl); dir[dl] = 0; if (dl == 0) { dir[0] = '/'; dir[1] = 0; } }
    else { dir[0] = 0; }
    e = sio__read_volume(v, d, n, 0, dir, err);
    sio__dealloc(a, dir); sio__dealloc(a, d);
    return e;
}
SHAPE_IO_DEF sio_result sio_write_nifti_file_ex(const char *path, const sio_volume *v, int datatype_code, int gzip,
                                                sio_error *err, const sio_allocator *a)
{
    void *d; size_t n; sio_result e;
    if (!path) return sio__fail(err, SIO_ERR_ARG, 0, 0, "NULL path");
    if (sio__ends_with(path, ".gz")) gzip = 1;   /* the name promises gzip */
    if ((e = sio_write_nifti_mem_ex(&d, &n, v, datatype_code, gzip, err, a))) return e;
    e = sio__write_atomic(path, d, n, err, a);
    sio__dealloc(a, d);
    return e;
}
#endif /* SIO_NO_STDIO */

/* ---- the plain names: the _ex calls with the default allocator */
SHAPE_IO_DEF sio_result sio_read_mesh_mem(sio_mesh *m, const void *data, size_t size, sio_format fmt, sio_error *err)
{ return sio_read_mesh_mem_ex(m, data, size, fmt, err, NULL); }
SHAPE_IO_DEF sio_result sio_write_mesh_mem(void **out, size_t *out_size, const sio_mesh *m, sio_format fmt, sio_error *err)
{ return sio_write_mesh_mem_ex(out, out_size, m, fmt, err, NULL); }
SHAPE_IO_DEF sio_result sio_read_volume_mem(sio_volume *v, const void *data, size_t size, sio_error *err)
{ return sio_read_volume_mem_ex(v, data, size, err, NULL); }
SHAPE_IO_DEF sio_result sio_write_nifti_mem(void **out, size_t *out_size, const sio_volume *v, int datatype_code, int gzip, sio_error *err)
{ return sio_write_nifti_mem_ex(out, out_size, v, datatype_code, gzip, err, NULL); }
SHAPE_IO_DEF sio_result sio_gzip_mem(void **out, size_t *out_size, const void *data, size_t size, sio_error *err)
{ return sio_gzip_mem_ex(out, out_size, data, size, err, NULL); }
#ifndef SIO_NO_STDIO
SHAPE_IO_DEF sio_result sio_read_mesh_file(sio_mesh *m, const char *path, sio_error *err)
{ return sio_read_mesh_file_ex(m, path, err, NULL); }
SHAPE_IO_DEF sio_result sio_write_mesh_file(const char *path, const sio_mesh *m, sio_format fmt, sio_error *err)
{ return sio_write_mesh_file_ex(path, m, fmt, err, NULL); }
SHAPE_IO_DEF sio_result sio_read_volume_file(sio_volume *v, const char *path, sio_error *err)
{ return sio_read_volume_file_ex(v, path, err, NULL); }
SHAPE_IO_DEF sio_result sio_write_nifti_file(const char *path, const sio_volume *v, int datatype_code, int gzip, sio_error *err)
{ return sio_write_nifti_file_ex(path, v, datatype_code, gzip, err, NULL); }
#endif

/* ---- end of allocating part */
#endif /* SHAPE_IO_NO_MALLOC */
#endif /* SHAPE_IO_IMPLEMENTATION */

/*
   LICENCE
   MIT License
   
   Copyright (c) 2026 the shapekit authors
   
   Permission is hereby granted, free of charge, to any person obtaining a copy
   of this software and associated documentation files (the "Software"), to deal
   in the Software without restriction, including without limitation the rights
   to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
   copies of the Software, and to permit persons to whom the Software is
   furnished to do so, subject to the following conditions:
   
   The above copyright notice and this permission notice shall be included in all
   copies or substantial portions of the Software.
   
   THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
   IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
   FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
   AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
   LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
   OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
   SOFTWARE.
*/
