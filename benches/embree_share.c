// Where a renderer's time goes: an LD_PRELOAD shim that counts the rays (active lanes)
// a process passes to Embree 3's trace calls and the time spent inside them (rdtsc).
// It covers halfway (Debian's libembree3: rtcIntersect1 / rtcOccluded1) and Mitsuba 3's
// wheel (its own libembree3, in namespace `mitsuba`: the 1-, 4-, 8- and 16-wide calls).
// Driven by benches/embree_share.py; not part of the renderer.
//
// The timer's two rdtsc per call (some 50 cycles) count as Embree time, so the share is
// a slight overestimate, more for single-ray calls than for packets.
//
// Build: cc -O2 -shared -fPIC -o embree_share.so benches/embree_share.c -ldl
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <time.h>
#include <x86intrin.h>

// Per-thread tallies (no shared cache line on the hot path), registered on first use.
struct tally {
  uint64_t cycles[2], lanes[2], calls;
};
#define MAX_THREADS 1024
static struct tally *threads[MAX_THREADS];
static _Atomic int thread_count;
static __thread struct tally *mine;

static struct tally *tally(void) {
  if (!mine) {
    mine = calloc(1, sizeof *mine);
    int k = thread_count++;
    if (k >= MAX_THREADS) abort();
    threads[k] = mine;
  }
  return mine;
}

// The real function: the next definition in the global scope (halfway), or in the
// library SHIM_EMBREE names (Mitsuba's, which Python loads with RTLD_LOCAL).
static void *real_symbol(const char *name) {
  void *f = dlsym(RTLD_NEXT, name);
  const char *lib = getenv("SHIM_EMBREE");
  if (!f && lib) {
    void *h = dlopen(lib, RTLD_NOW | RTLD_NOLOAD);
    if (h) f = dlsym(h, name);
  }
  if (!f) {
    fprintf(stderr, "embree-share: %s not found (set SHIM_EMBREE to the library)\n", name);
    abort();
  }
  return f;
}

enum { CLOSEST = 0, ANY_HIT = 1 };
typedef void (*single_fn)(void *, void *, void *);
typedef void (*packet_fn)(const int *, void *, void *, void *);

#define SINGLE(sym, kind)                                           \
  void sym(void *scene, void *context, void *ray) {                 \
    static single_fn real;                                          \
    if (!real) real = (single_fn)real_symbol(#sym);                 \
    struct tally *t = tally();                                      \
    uint64_t t0 = __rdtsc();                                        \
    real(scene, context, ray);                                      \
    t->cycles[kind] += __rdtsc() - t0;                              \
    t->lanes[kind] += 1;                                            \
    t->calls += 1;                                                  \
  }

#define PACKET(sym, width, kind)                                    \
  void sym(const int *valid, void *scene, void *context, void *ray) { \
    static packet_fn real;                                          \
    if (!real) real = (packet_fn)real_symbol(#sym);                 \
    struct tally *t = tally();                                      \
    uint64_t t0 = __rdtsc();                                        \
    real(valid, scene, context, ray);                               \
    t->cycles[kind] += __rdtsc() - t0;                              \
    for (int i = 0; i < (width); i++) t->lanes[kind] += valid[i] != 0; \
    t->calls += 1;                                                  \
  }

SINGLE(rtcIntersect1, CLOSEST)
SINGLE(rtcOccluded1, ANY_HIT)
SINGLE(_ZN7mitsuba13rtcIntersect1EPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_9RTCRayHitE, CLOSEST)
SINGLE(_ZN7mitsuba12rtcOccluded1EPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_6RTCRayE, ANY_HIT)
PACKET(_ZN7mitsuba13rtcIntersect4EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_10RTCRayHit4E, 4, CLOSEST)
PACKET(_ZN7mitsuba13rtcIntersect8EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_10RTCRayHit8E, 8, CLOSEST)
PACKET(_ZN7mitsuba14rtcIntersect16EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_11RTCRayHit16E, 16, CLOSEST)
PACKET(_ZN7mitsuba12rtcOccluded4EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_7RTCRay4E, 4, ANY_HIT)
PACKET(_ZN7mitsuba12rtcOccluded8EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_7RTCRay8E, 8, ANY_HIT)
PACKET(_ZN7mitsuba13rtcOccluded16EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_8RTCRay16E, 16, ANY_HIT)

static double tsc_hz, cpu_start, wall_start;

static double cpu_seconds(void) {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_utime.tv_usec * 1e-6 + u.ru_stime.tv_sec + u.ru_stime.tv_usec * 1e-6;
}

static double wall_seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

__attribute__((constructor)) static void calibrate(void) {
  struct timespec pause = {0, 200000000};
  double w0 = wall_seconds();
  uint64_t c0 = __rdtsc();
  nanosleep(&pause, NULL);
  tsc_hz = (__rdtsc() - c0) / (wall_seconds() - w0);
  cpu_start = cpu_seconds();
  wall_start = wall_seconds();
}

// Python calls these (ctypes) around a timed window; otherwise the whole process is
// reported at exit. Reset while no trace call runs.
void shim_reset(void) {
  for (int k = 0; k < thread_count; k++) *threads[k] = (struct tally){0};
  cpu_start = cpu_seconds();
  wall_start = wall_seconds();
}

void shim_report(const char *tag) {
  struct tally sum = {0};
  for (int k = 0; k < thread_count; k++) {
    for (int i = 0; i < 2; i++) {
      sum.cycles[i] += threads[k]->cycles[i];
      sum.lanes[i] += threads[k]->lanes[i];
    }
    sum.calls += threads[k]->calls;
  }
  double closest = sum.cycles[CLOSEST] / tsc_hz, any = sum.cycles[ANY_HIT] / tsc_hz;
  double cpu = cpu_seconds() - cpu_start, wall = wall_seconds() - wall_start;
  double rays = (double)(sum.lanes[CLOSEST] + sum.lanes[ANY_HIT]);
  // One machine-readable line: benches/embree_share.py parses it.
  fprintf(stderr,
          "embree-share %s: closest_rays=%llu closest_s=%.4f anyhit_rays=%llu anyhit_s=%.4f "
          "calls=%llu cpu_s=%.4f wall_s=%.4f share=%.4f mrays_per_s=%.4f\n",
          tag, (unsigned long long)sum.lanes[CLOSEST], closest, (unsigned long long)sum.lanes[ANY_HIT], any,
          (unsigned long long)sum.calls, cpu, wall, cpu > 0 ? (closest + any) / cpu : 0.0,
          wall > 0 ? rays / wall / 1e6 : 0.0);
}

__attribute__((destructor)) static void report_at_exit(void) {
  if (!getenv("SHIM_QUIET")) shim_report("process");
}
