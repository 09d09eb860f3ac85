/* Two contexts fitting concurrently from two threads (the in-situ case: two solvers, or two time steps,
 * in one process). Each thread fits its own points several times while the other does the same; every
 * result must equal, bit for bit, a fit of the same points made alone beforehand, and each thread's error
 * message must be its own (thread-local last error). Built and run under ThreadSanitizer by check.sh. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <pthread.h>

#include "test_util.h"

enum { kPoints = 300, kRounds = 3 };

typedef struct {
  double xyz[3 * kPoints];
  double values[kPoints];
  egk_kernel reference[kPoints];
  int mismatches;
  int own_message_ok;
  unsigned threads; /* worker threads inside egk_fit */
} Job;

static void make_points(Job* job, unsigned long long seed) {
  for (int i = 0; i < kPoints; ++i) {
    for (int d = 0; d < 3; ++d) job->xyz[3 * i + d] = test_random(&seed);
    job->values[i] = sin(4.0 * job->xyz[3 * i]) + job->xyz[3 * i + 2];
  }
}

/* Fits the job's points; returns the ensemble (NULL on failure). */
static egk_ensemble fit_job(const Job* job) {
  egk_context context = NULL;
  if (egk_context_create(&context) != EGK_OK) return NULL;
  egk_ensemble ensemble = NULL;
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.threads = job->threads;
  if (egk_context_set_points(context, job->xyz, job->xyz + 1, job->xyz + 2, kPoints, 3 * sizeof(double),
                             EGK_ARRAY_BORROW) == EGK_OK &&
      egk_context_set_values(context, job->values, kPoints, 0, EGK_ARRAY_BORROW) == EGK_OK)
    egk_fit(context, &options, &ensemble);
  egk_context_release(context);
  return ensemble;
}

static int same_kernel(const egk_kernel* a, const egk_kernel* b) {
  return memcmp(a->center, b->center, sizeof a->center) == 0 && a->value == b->value &&
         memcmp(a->rotation, b->rotation, sizeof a->rotation) == 0 &&
         memcmp(a->axes, b->axes, sizeof a->axes) == 0 && a->energy == b->energy && a->flags == b->flags;
}

static void* run_job(void* argument) {
  Job* job = argument;
  for (int round = 0; round < kRounds; ++round) {
    egk_ensemble ensemble = fit_job(job);
    if (!ensemble) {
      ++job->mismatches;
      continue;
    }
    for (size_t i = 0; i < kPoints; ++i) {
      egk_kernel k;
      k.struct_size = sizeof k;
      if (egk_ensemble_get_kernel(ensemble, i, &k) != EGK_OK || !same_kernel(&k, &job->reference[i]))
        ++job->mismatches;
    }
    egk_ensemble_release(ensemble);
    /* A failing call on this thread: its message is this thread's, whatever the other thread does. */
    char expected[64];
    snprintf(expected, sizeof expected, "need at least 4 points, got %d", 1 + job->threads);
    egk_context context = NULL;
    egk_context_create(&context);
    egk_context_set_points(context, job->xyz, job->xyz + 1, job->xyz + 2, 1 + job->threads,
                           3 * sizeof(double), EGK_ARRAY_BORROW);
    egk_ensemble none = NULL;
    const egk_status status = egk_fit(context, NULL, &none);
    job->own_message_ok += status == EGK_ERROR_TOO_FEW_POINTS && strstr(egk_last_error_message(), expected);
    egk_context_release(context);
  }
  return NULL;
}

static void test_two_contexts_two_threads(void** state) {
  (void)state;
  static Job jobs[2];
  for (int j = 0; j < 2; ++j) {
    make_points(&jobs[j], 11 + 7 * (unsigned long long)j);
    jobs[j].threads = 1 + (unsigned)j; /* one fit single-threaded, one with its own 2 workers */
    egk_ensemble alone = fit_job(&jobs[j]);
    assert_non_null(alone);
    for (size_t i = 0; i < kPoints; ++i) jobs[j].reference[i] = test_kernel(alone, i);
    egk_ensemble_release(alone);
  }
  pthread_t threads[2];
  for (int j = 0; j < 2; ++j) assert_int_equal(pthread_create(&threads[j], NULL, run_job, &jobs[j]), 0);
  for (int j = 0; j < 2; ++j) assert_int_equal(pthread_join(threads[j], NULL), 0);
  for (int j = 0; j < 2; ++j) {
    print_message("thread %d: %d kernel mismatches in %d rounds, own message %d/%d\n", j, jobs[j].mismatches,
                  kRounds, jobs[j].own_message_ok, kRounds);
    assert_int_equal(jobs[j].mismatches, 0);
    assert_int_equal(jobs[j].own_message_ok, kRounds);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_two_contexts_two_threads)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
