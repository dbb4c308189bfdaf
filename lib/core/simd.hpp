#pragma once
// A few whole-vector helpers over GCC vector extensions for the pair kernel and the cell
// search: kVec doubles per vector (4 with AVX, else 2), the same IEEE operations as scalar
// code lane by lane, loads and stores that need no alignment, and lane selection without
// branches. Square roots use the instruction (never the libm call that a scalar std::sqrt
// needs for errno).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#if defined(__SSE2__)
#include <immintrin.h>
#endif

namespace percola::simd {

#if defined(__AVX__)
inline constexpr int kVec = 4;
#else
inline constexpr int kVec = 2;
#endif
typedef double vdouble __attribute__((vector_size(kVec * sizeof(double))));
typedef std::int64_t vmask __attribute__((vector_size(kVec * sizeof(double))));

inline vdouble vload(const double* p) {
  vdouble v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void vstore(double* p, vdouble v) { std::memcpy(p, &v, sizeof v); }
inline vdouble vsplat(double x) { return vdouble{} + x; }
inline vdouble vselect(vmask m, vdouble a, vdouble b) { return m ? a : b; }
inline vdouble vsqrt(vdouble x) {
#if defined(__AVX__)
  return vdouble(_mm256_sqrt_pd(__m256d(x)));
#elif defined(__SSE2__)
  return vdouble(_mm_sqrt_pd(__m128d(x)));
#else
  for (int k = 0; k < kVec; ++k) x[k] = std::sqrt(x[k]);
  return x;
#endif
}
inline vdouble vabs(vdouble x) {  // clears the sign bits, as fabs does
  return vdouble(vmask(x) & (vmask{} + std::numeric_limits<std::int64_t>::max()));
}
// Bit l set where lane l of the mask is set.
inline unsigned bits(vmask m) {
#if defined(__AVX__)
  return unsigned(_mm256_movemask_pd(__m256d(m)));
#else
  unsigned b = 0;
  for (int k = 0; k < kVec; ++k) b |= (m[k] != 0 ? 1u : 0u) << k;
  return b;
#endif
}

#if defined(__AVX__)
// Four rows of four doubles to four columns (a 4 x 4 transpose), in place.
inline void transpose(vdouble& r0, vdouble& r1, vdouble& r2, vdouble& r3) {
  const vdouble t0 = __builtin_shuffle(r0, r1, vmask{0, 4, 2, 6});
  const vdouble t1 = __builtin_shuffle(r0, r1, vmask{1, 5, 3, 7});
  const vdouble t2 = __builtin_shuffle(r2, r3, vmask{0, 4, 2, 6});
  const vdouble t3 = __builtin_shuffle(r2, r3, vmask{1, 5, 3, 7});
  r0 = __builtin_shuffle(t0, t2, vmask{0, 1, 4, 5});
  r1 = __builtin_shuffle(t1, t3, vmask{0, 1, 4, 5});
  r2 = __builtin_shuffle(t0, t2, vmask{2, 3, 6, 7});
  r3 = __builtin_shuffle(t1, t3, vmask{2, 3, 6, 7});
}
#endif

}  // namespace percola::simd
