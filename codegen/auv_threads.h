/*
 * The thread pool of the batch drivers (driver.c, env_driver.c, lanes.c).
 *
 * worker(arg) runs on up to n_threads threads, never more than n_items, the
 * caller being thread 0; each worker takes the next item itself (an atomic
 * counter in arg) until none is left, so items that end early free their
 * thread.  Returns the number of threads used; *failed is set when a worker
 * returned non-NULL (e.g. could not get memory).
 */
#ifndef AUV_THREADS_H
#define AUV_THREADS_H

#include <pthread.h>
#include <stdint.h>

static int auv_run_threads(void *(*worker)(void *), void *arg, int n_threads, int64_t n_items, int *failed) {
    if (n_threads > n_items) n_threads = (int)n_items;
    if (n_threads < 1) n_threads = 1;
    pthread_t tid[n_threads];
    int started = 0;
    *failed = 0;
    for (int i = 1; i < n_threads; i++) {
        if (pthread_create(&tid[started], NULL, worker, arg) != 0) break;
        started++;
    }
    *failed |= worker(arg) != NULL;
    for (int i = 0; i < started; i++) {
        void *r;
        pthread_join(tid[i], &r);
        *failed |= r != NULL;
    }
    return started + 1;
}

#endif
