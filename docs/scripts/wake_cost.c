// What a sleep of each length costs on one core (docs/benchmarks.md §13):
// how late clock_nanosleep to an absolute instant woke (p50, p99), and how
// long a walk over a buffer that was warm before the sleep took after it
// (a cold cache after the wake-up shows there). Length 0 is a spin of
// 100 µs instead of a sleep. 1 ns timer slack; SCHED_FIFO 50 with FIFO=1.
//   cc -O2 -DWS='(256*1024)' -o /tmp/wake_cost docs/scripts/wake_cost.c
//   /tmp/wake_cost CORE [SLEEPS_PER_LENGTH]
#define _GNU_SOURCE
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>

#ifndef WS
#define WS (48 * 1024)
#endif

static inline uint64_t now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1000000000ull + t.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
  return x < y ? -1 : x > y;
}

static volatile unsigned char ws[WS];

int main(int argc, char **argv) {
  int cpu = argc > 1 ? atoi(argv[1]) : 1;
  int n = argc > 2 ? atoi(argv[2]) : 1000;
  cpu_set_t s;
  CPU_ZERO(&s);
  CPU_SET(cpu, &s);
  if (sched_setaffinity(0, sizeof s, &s) != 0) {
    perror("sched_setaffinity");
    return 1;
  }
  memset((void *)ws, 1, WS);
  prctl(PR_SET_TIMERSLACK, 1);
  struct sched_param sp = {.sched_priority = 50};
  if (getenv("FIFO") && sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
    perror("SCHED_FIFO");
    return 1;
  }
  int lens[] = {0, 20, 50, 100, 150, 200, 225, 250, 300, 500, 900};
  uint64_t *late = malloc(n * sizeof *late), *walk = malloc(n * sizeof *walk);
  printf("%8s %10s %10s %10s %10s   (ns)\n", "sleep_us", "late_p50", "late_p99", "walk_p50",
         "walk_p99");
  for (unsigned li = 0; li < sizeof lens / sizeof *lens; li++) {
    int us = lens[li];
    for (int i = 0; i < n; i++) {
      uint64_t t = now() + (us ? us : 100) * 1000ull;
      if (us) {
        struct timespec ts = {t / 1000000000ull, t % 1000000000ull};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, 0);
      } else {
        while (now() < t) __builtin_ia32_pause();
      }
      uint64_t w = now();
      late[i] = w > t ? w - t : 0;
      unsigned sum = 0;
      uint64_t a = now();
      for (int j = 0; j < WS; j += 64) sum += ws[j];
      walk[i] = now() - a;
      (void)sum;
    }
    qsort(late, n, sizeof *late, cmp);
    qsort(walk, n, sizeof *walk, cmp);
    printf("%8d %10lu %10lu %10lu %10lu\n", us, (unsigned long)late[n / 2],
           (unsigned long)late[n * 99 / 100], (unsigned long)walk[n / 2],
           (unsigned long)walk[n * 99 / 100]);
  }
  free(late);
  free(walk);
  return 0;
}
