/*
 * The batch driver: rows of configurations cut into contiguous blocks, one per thread, each
 * block with its own scratch, DQG_LANES rows side by side and then the remaining rows one
 * by one. POSIX threads where available, Windows threads on Windows, serial elsewhere.
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L
#endif

#include "batch.h"

#include <stdint.h>
#include <stdlib.h>

#include "passes.h"

#if defined(_WIN32)
#define DQG_WIN32_THREADS 1
#include <windows.h>
#include <process.h>
#elif defined(__unix__) || defined(__unix) || (defined(__APPLE__) && defined(__MACH__))
#include <unistd.h>
#if defined(_POSIX_THREADS) && (_POSIX_THREADS + 0) > 0
#define DQG_POSIX_THREADS 1
#include <pthread.h>
#endif
#endif

/* Scratch is aligned to 64 bytes (a cache line, an AVX-512 vector): malloc's alignment,
 * at least 8 bytes, plus up to this many doubles. */
#define ALIGN_BYTES 64
#define ALIGN_DOUBLES (ALIGN_BYTES / sizeof(double))

static double *align_scratch(double *raw)
{
    const size_t misalign = (size_t)((uintptr_t)raw % ALIGN_BYTES);
    return misalign ? raw + (ALIGN_BYTES - misalign) / sizeof(double) : raw;
}

/* What every block of a batch shares, read only. */
struct job {
    const dqg_plan *plan;
    const double *g0;
    const double *q;
    double *out;
};

ptrdiff_t dqg_gravity_one(const dqg_plan *plan, const double *g0, const double *q, double *out)
{
    double stack[DQG_WORK_SIZE(DQG_STACK_JOINTS)];
    double *heap;
    ptrdiff_t bad;
    if (plan->n <= DQG_STACK_JOINTS)
        return dqg_passes(plan, g0, q, out, stack);
    heap = malloc(DQG_WORK_SIZE(plan->n) * sizeof(double));
    if (heap == NULL)
        return DQG_NO_MEMORY;
    bad = dqg_passes(plan, g0, q, out, heap);
    free(heap);
    return bad;
}

/* Rows start .. stop - 1 of a job, with scratch of their own: DQG_LANES at a time, then
 * singly. */
static ptrdiff_t run_block(const struct job *job, ptrdiff_t start, ptrdiff_t stop)
{
    const ptrdiff_t n = job->plan->n;
    const int lanes = n <= DQG_LANES_MAX_JOINTS && stop - start >= DQG_LANES;
    double stack[DQG_WORK_SIZE(DQG_STACK_JOINTS)];
    double *heap = NULL;
    double *work = stack;
    ptrdiff_t bad = 0;
    ptrdiff_t j = start;

    if (lanes || n > DQG_STACK_JOINTS) {
        /* the lanes' scratch is bigger than one configuration's and serves the tail too */
        const size_t size = lanes ? dqg_lanes_work_size(n) : DQG_WORK_SIZE(n);
        heap = malloc((size + ALIGN_DOUBLES) * sizeof(double));
        if (heap == NULL)
            return DQG_NO_MEMORY;
        work = align_scratch(heap);
    }
    if (lanes) {
        for (; j + DQG_LANES <= stop; j += DQG_LANES)
            bad += dqg_passes_lanes(job->plan, job->g0, job->q + j * n, job->out + j * n, work);
    }
    for (; j < stop; ++j)
        bad += dqg_passes(job->plan, job->g0, job->q + j * n, job->out + j * n, work);
    free(heap);
    return bad;
}

/* run_block as a dqg_block_fn. */
static ptrdiff_t run_job(const void *job, ptrdiff_t start, ptrdiff_t stop)
{
    return run_block((const struct job *)job, start, stop);
}

#if defined(DQG_POSIX_THREADS) || defined(DQG_WIN32_THREADS)

/* One thread's share of a batch. */
struct block {
    dqg_block_fn run;
    const void *job;
    ptrdiff_t start;
    ptrdiff_t stop;
    ptrdiff_t bad;
    int started;
#if defined(DQG_POSIX_THREADS)
    pthread_t thread;
#else
    HANDLE thread;
#endif
};

#if defined(DQG_POSIX_THREADS)
static void *block_main(void *arg)
{
    struct block *block = (struct block *)arg;
    block->bad = block->run(block->job, block->start, block->stop);
    return NULL;
}

static int block_start(struct block *block)
{
    return pthread_create(&block->thread, NULL, block_main, block) == 0;
}

static void block_join(struct block *block)
{
    pthread_join(block->thread, NULL);
}
#else
static unsigned __stdcall block_main(void *arg)
{
    struct block *block = (struct block *)arg;
    block->bad = block->run(block->job, block->start, block->stop);
    return 0;
}

static int block_start(struct block *block)
{
    const uintptr_t handle = _beginthreadex(NULL, 0, block_main, block, 0, NULL);
    block->thread = (HANDLE)handle;
    return handle != 0;
}

static void block_join(struct block *block)
{
    WaitForSingleObject(block->thread, INFINITE);
    CloseHandle(block->thread);
}
#endif

/* rows cut into `threads` contiguous blocks of sizes differing by at most one; block 0 runs
 * on the calling thread, and so does any block whose thread could not be started. */
static ptrdiff_t run_parallel(dqg_block_fn run, const void *job, ptrdiff_t rows, int threads)
{
    const ptrdiff_t size = rows / threads;
    const ptrdiff_t extra = rows % threads;
    struct block *blocks = (struct block *)malloc((size_t)threads * sizeof *blocks);
    ptrdiff_t bad = 0;
    int failed = 0;
    int k;

    if (blocks == NULL)
        return run(job, 0, rows);
    for (k = 0; k < threads; ++k) {
        blocks[k].run = run;
        blocks[k].job = job;
        blocks[k].start = k * size + (k < extra ? k : extra);
        blocks[k].stop = blocks[k].start + size + (k < extra ? 1 : 0);
        blocks[k].bad = 0;
        blocks[k].started = k > 0 && block_start(&blocks[k]);
    }
    blocks[0].bad = run(job, blocks[0].start, blocks[0].stop);
    for (k = 1; k < threads; ++k) {
        if (blocks[k].started)
            block_join(&blocks[k]);
        else
            blocks[k].bad = run(job, blocks[k].start, blocks[k].stop);
    }
    for (k = 0; k < threads; ++k) {
        if (blocks[k].bad < 0)
            failed = 1;
        else
            bad += blocks[k].bad;
    }
    free(blocks);
    return failed ? DQG_NO_MEMORY : bad;
}

#endif /* threads */

ptrdiff_t dqg_gravity_rows(const dqg_plan *plan, const double *g0, const double *q, double *out,
                           ptrdiff_t rows, int threads)
{
    struct job job;
    job.plan = plan;
    job.g0 = g0;
    job.q = q;
    job.out = out;
    if (rows <= 0 || plan->n <= 0)
        return 0;
    return dqg_split_rows(run_job, &job, rows,
                          rows * plan->n >= DQG_PARALLEL_MIN_WORK ? threads : 1);
}

ptrdiff_t dqg_split_rows(dqg_block_fn run, const void *job, ptrdiff_t rows, int threads)
{
    if (rows <= 0)
        return 0;
#if defined(DQG_POSIX_THREADS) || defined(DQG_WIN32_THREADS)
    if (threads > 1 && rows > 1) {
        if (threads > DQG_MAX_THREADS)
            threads = DQG_MAX_THREADS;
        if (rows < threads)
            threads = (int)rows;
        return run_parallel(run, job, rows, threads);
    }
#else
    (void)threads;
#endif
    return run(job, 0, rows);
}

ptrdiff_t dqg_passes_rows(const dqg_plan *plan, const double *g0, const double *q, double *out,
                          double *centroids, double *gravity, ptrdiff_t rows)
{
    const ptrdiff_t n = plan->n;
    double stack[DQG_WORK_SIZE(DQG_STACK_JOINTS)];
    double *heap = NULL;
    double *work = stack;
    ptrdiff_t bad = 0;
    ptrdiff_t i, j;
    int c;

    if (rows <= 0 || n <= 0)
        return 0;
    if (n > DQG_STACK_JOINTS) {
        heap = malloc(DQG_WORK_SIZE(n) * sizeof(double));
        if (heap == NULL)
            return DQG_NO_MEMORY;
        work = heap;
    }
    for (j = 0; j < rows; ++j) {
        bad += dqg_passes(plan, g0, q + j * n, out + j * n, work);
        for (i = 0; i < n; ++i) {
            for (c = 0; c < 4; ++c)
                centroids[(j * n + i) * 4 + c] = work[i * DQG_WORK_ROW + DQG_WORK_A + c];
            for (c = 0; c < 3; ++c)
                gravity[(j * n + i) * 3 + c] = work[i * DQG_WORK_ROW + DQG_WORK_G + c];
        }
    }
    free(heap);
    return bad;
}

const char *dqg_threading(void)
{
#if defined(DQG_POSIX_THREADS)
    return "posix";
#elif defined(DQG_WIN32_THREADS)
    return "win32";
#else
    return "none";
#endif
}
