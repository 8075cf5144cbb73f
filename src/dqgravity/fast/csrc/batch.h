/*
 * Batches of configurations over the passes of passes.h: scratch per call (or per thread),
 * DQG_LANES configurations side by side, and several threads for big batches.
 */
#ifndef DQGRAVITY_BATCH_H
#define DQGRAVITY_BATCH_H

#include <stddef.h>

#include "passes.h"

/* Returned instead of a count when scratch could not be allocated. */
#define DQG_NO_MEMORY (-1)

/* Models up to this many joints keep one configuration's scratch on the stack. */
#define DQG_STACK_JOINTS 64

/* The most threads a batch is split over. */
#define DQG_MAX_THREADS 1024

/* With a plan that has limits (plan->lower, plan->upper), the passes test each
 * configuration (or DQG_LANES of them) against them and count a position outside with
 * the NaN and infinite ones (passes.h): a positive count means "outside the limits or not
 * finite", and out is then not to be used. With limits, out must not be q itself: a
 * configuration computed before the test failed may have been written over it. */

/* Efforts for one configuration, q and out (n,) (out may be q), with a packed plan of n
 * joints (dqg_pack). Returns the NaN/inf count of q, or DQG_NO_MEMORY. */
ptrdiff_t dqg_gravity_one(const dqg_plan *plan, const double *g0, const double *q, double *out);

/* Efforts for q (rows, n) to out (rows, n), which may be q itself but must not otherwise
 * overlap q, the plan or g0 (n the plan's joints): DQG_LANES rows at a time for models of up to
 * DQG_LANES_MAX_JOINTS joints, then row by row; split over up to `threads` threads
 * (contiguous blocks of rows, each thread with its own scratch) when there are several
 * rows and rows * n >= DQG_PARALLEL_MIN_WORK. Returns the NaN/inf count of q, or
 * DQG_NO_MEMORY. */
ptrdiff_t dqg_gravity_rows(const dqg_plan *plan, const double *g0, const double *q, double *out,
                           ptrdiff_t rows, int threads);

/* Efforts (rows, n), accumulated centroids A_i (rows, n, 4) and local gravity g_i
 * (rows, n, 3) for q (rows, n), on the calling thread. Returns the NaN/inf count of q, or
 * DQG_NO_MEMORY. */
ptrdiff_t dqg_passes_rows(const dqg_plan *plan, const double *g0, const double *q, double *out,
                          double *centroids, double *gravity, ptrdiff_t rows);

/* Rows start .. stop - 1 of a job (read only, shared by every thread): a count, or
 * DQG_NO_MEMORY. */
typedef ptrdiff_t (*dqg_block_fn)(const void *job, ptrdiff_t start, ptrdiff_t stop);

/* run(job, ...) over rows cut into up to `threads` contiguous blocks of sizes differing by
 * at most one, one thread each (the first on the calling thread, and any whose thread
 * could not start); serially for threads <= 1 or a build without threads. Returns the sum
 * of the blocks' counts, or DQG_NO_MEMORY if any block ran out. The caller decides whether
 * a batch is worth several threads. */
ptrdiff_t dqg_split_rows(dqg_block_fn run, const void *job, ptrdiff_t rows, int threads);

/* "posix", "win32" or "none": how dqg_gravity_rows runs threads in this build. */
const char *dqg_threading(void);

#endif /* DQGRAVITY_BATCH_H */
