#pragma once
// What the CPU the program runs on can do, asked once. The vector kernels (the spring bonds, the
// flat joint's elements, the linear contacts) are compiled for AVX-512 beside their scalar kernels
// and chosen at run time with this, so one build runs on every x86-64 CPU.

namespace grainlab {

// AVX-512 F, VL, BW and DQ: the subsets the vector kernels use.
inline bool cpu_has_avx512() {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                          __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq");
  return has;
#else
  return false;
#endif
}

}  // namespace grainlab
