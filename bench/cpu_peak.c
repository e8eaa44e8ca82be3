// The CPU's own multiply-add throughput, beside `occflow bench ops --filter fma_peak` (what
// lavapipe's code reaches): 10 independent accumulators a loop, as vmulps + vaddps (what
// lavapipe emits: it splits every fma) and as vfmadd231ps, at 256 and 512 bits, one thread.
// Needs an x86-64 CPU with AVX-512F (the 512-bit rows are skipped without it).
//   cc -O2 -mavx512f bench/cpu_peak.c -o /tmp/cpu_peak && /tmp/cpu_peak [ITERATIONS]
// (ITERATIONS: of the 10 multiply-adds a loop, default 20,000,000; fewer for a quick check.)
// Run one a core at once (`/tmp/cpu_peak & /tmp/cpu_peak; wait`) for both cores' figures.
// The "body" rows repeat the zmm multiply-add block with one operand from memory (as
// lavapipe's conv bodies reload their x values from the stack, at 32-bit displacements)
// until a loop's straight-line body is 1.7 KB to 270 KB: whether code that no longer fits
// the instruction caches, streamed from L2, slows the arithmetic.
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static long iterations = 20000000;

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

// Ten accumulators r0-r9; multiply-add sources r20-r29 and r31, product temporaries r10-r19.
#define MA(R, I)                                                                                   \
  "vmulps %%" R "31, %%" R "2" #I ", %%" R "1" #I "\n\tvaddps %%" R "1" #I ", %%" R #I ", %%" R #I \
  "\n\t"
#define FMA(R, I) "vfmadd231ps %%" R "2" #I ", %%" R "31, %%" R #I "\n\t"
#define TEN(M, R) M(R, 0) M(R, 1) M(R, 2) M(R, 3) M(R, 4) M(R, 5) M(R, 6) M(R, 7) M(R, 8) M(R, 9)
#define LOOP(NAME, BODY)                                                       \
  static void NAME(long n) {                                                   \
    __asm__ volatile("1:\n\t" BODY "dec %0\n\tjnz 1b" : "+r"(n) : : "memory"); \
  }
// The memory operand at 16 KB + I * 64 from %1 (a 32-bit displacement, as in a big frame).
#define MAM(R, I)                                                                                \
  "vmulps 16384+" #I "*64(%1), %%" R "2" #I ", %%" R "1" #I "\n\tvaddps %%" R "1" #I ", %%" R #I \
  ", %%" R #I "\n\t"
#define BODY_LOOP(NAME, REPS)                                                                \
  static void NAME(long n, const float* mem) {                                               \
    __asm__ volatile("1:\n\t.rept " #REPS "\n\t" TEN(MAM, "zmm") ".endr\n\tdec %0\n\tjnz 1b" \
                     : "+r"(n)                                                               \
                     : "r"(mem)                                                              \
                     : "memory");                                                            \
  }
BODY_LOOP(body_1, 1)
BODY_LOOP(body_16, 16)
BODY_LOOP(body_64, 64)
BODY_LOOP(body_256, 256)
BODY_LOOP(body_384, 384)
BODY_LOOP(body_512, 512)
BODY_LOOP(body_768, 768)
BODY_LOOP(body_1024, 1024)
static float body_mem[8192] __attribute__((aligned(64)));
LOOP(ymm_mul_add, TEN(MA, "ymm"))
LOOP(zmm_mul_add, TEN(MA, "zmm"))
LOOP(ymm_fma, TEN(FMA, "ymm"))
LOOP(zmm_fma, TEN(FMA, "zmm"))

static void run(const char* name, void (*f)(long), int lanes) {
  const long n = iterations;
  const double t0 = now();
  f(n);
  const double t = now() - t0;
  printf("%-12s %6.1f GFLOP/s a core\n", name, n * 10.0 * lanes * 2 / t / 1e9);
}

static void run_body(const char* name, void (*f)(long, const float*), int reps) {
  const long n = iterations / reps > 0 ? iterations / reps : 1;
  const double t0 = now();
  f(n, body_mem);
  const double t = now() - t0;
  printf("%-12s %6.1f GFLOP/s a core (body %d x 10 multiply-adds)\n", name,
         n * reps * 10.0 * 16 * 2 / t / 1e9, reps);
}

int main(int argc, char** argv) {
  if (argc > 1) {
    char* end = NULL;
    iterations = strtol(argv[1], &end, 10);
    if (argc > 2 || *end != '\0' || iterations < 1) {
      fprintf(stderr, "usage: %s [ITERATIONS >= 1]\n", argv[0]);
      return 2;
    }
  }
  __builtin_cpu_init();
  const int avx512 = __builtin_cpu_supports("avx512f");
  for (int round = 0; round < 2; ++round) {
    run("ymm mul+add", ymm_mul_add, 8);
    run("ymm fma", ymm_fma, 8);
    if (avx512) {
      run("zmm mul+add", zmm_mul_add, 16);
      run("zmm fma", zmm_fma, 16);
      run_body("zmm body", body_1, 1);
      run_body("zmm body", body_16, 16);
      run_body("zmm body", body_64, 64);
      run_body("zmm body", body_256, 256);
      run_body("zmm body", body_384, 384);
      run_body("zmm body", body_512, 512);
      run_body("zmm body", body_768, 768);
      run_body("zmm body", body_1024, 1024);
    }
  }
  return 0;
}
