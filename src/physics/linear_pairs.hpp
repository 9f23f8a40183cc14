#pragma once
// The linear contact law (contact_linear.hpp) over the Verlet list, 8 pairs at a time with
// AVX-512 where the CPU has it.
//
// A batch is 8 consecutive pairs of the list, whoever their i ends are; lane k holds pair p0 + k.
// Each lane does LinearContact::evaluate's IEEE operations in the same order as
// System::pair_kernel's scalar loop (the build forms no fused multiply-adds), its branches as mask
// selects, and no lane reads another. The virial is added pair after pair in list order. So the
// state, the results and the virial are the scalar loop's bit for bit, for any batch and thread
// count. See docs/models/linear.md.
#include <cstddef>
#include <cstdint>

#include "core/types.hpp"
#include "physics/contact_linear.hpp"
#include "physics/virial_sum.hpp"

namespace grainlab {

// What a block of the pair kernel reads and writes, as plain pointers.
struct LinearPairArgs {
  const Vec3* x;
  const Vec3* v;
  const Vec3* w;  // angular velocities; null for point particles (no rotation)
  const Real* radius;
  const Real* inv_mass;
  const std::uint8_t* fix;
  const std::uint32_t* start;  // the pairs of particle i are start[i] .. start[i + 1]
  const std::uint32_t* j;
  const std::uint8_t* image;
  const Vec3* shifts;  // the 27 periodic image shifts (image_shifts)
  LinearContact::History* history;
  Vec3* f;   // force on i
  Vec3* ti;  // moment on i
  Vec3* tj;  // moment on j
  Real* fn;
  std::uint8_t* active;
  LinearContact::Params prm;  // the same for every pair
  Real dt;                    // the shear increment is v_s dt
  int dim;
  bool vir;        // sum the virial
  bool weigh;      // a decomposed part: pairs with a ghost count by virial_share
  bool uses_mass;  // some dashpot acts: the reduced mass is needed
};

// Whether linear_pairs_avx512 can run here (an AVX-512 build on a CPU that has it).
bool linear_pairs_vector();

// The pairs of particles [begin, end), 8 at a time; adds their virial to `virial` pair after pair.
void linear_pairs_avx512(const LinearPairArgs& a, std::size_t begin, std::size_t end, VirialSum& virial);

}  // namespace grainlab
