// Micro-benchmarks of the engine's kernels, so that a change's effect is seen in isolation.
// Run: build/bench/grainlab_micro [--benchmark_filter=...]. Not part of the test suite.
#include <benchmark/benchmark.h>

#include "core/rng.hpp"
#include "genesis/generate.hpp"
#include "neighbor/cell_grid.hpp"
#include "neighbor/pair_list.hpp"
#include "genesis/spring_network.hpp"
#include "physics/bond_spring.hpp"
#include "physics/contact_linear.hpp"
#include "physics/flat_joint.hpp"
#include "physics/system.hpp"

using namespace grainlab;

namespace {

System packing(int side) { return dense_cubic_packing(side, 1e-3, 1); }

void BM_LinearContactEvaluate(benchmark::State& state) {
  const LinearContact::Params p{1e8, 1.5, 0.5, 0.1, 0.1};
  const auto k = LinearContact::stiffness(p, 1e-3, 1.2e-3, 3);
  Rng rng(2);
  std::vector<Vec3> n(1024), v(1024);
  for (int i = 0; i < 1024; ++i) {
    n[i] = Vec3(rng.normal(), rng.normal(), rng.normal()).normalized();
    v[i] = Vec3(rng.normal(), rng.normal(), rng.normal()) * 1e-2;
  }
  std::vector<LinearContact::History> h(1024);
  std::size_t i = 0;
  for (auto _ : state) {
    const PairGeom g{n[i & 1023], 2.2e-3 - 1e-6, 2.2e-3, 1e-6, v[i & 1023], 1e-5};
    auto r = LinearContact::evaluate(p, k, g, 1e-7, h[i & 1023]);
    benchmark::DoNotOptimize(r);
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LinearContactEvaluate);

// One flat-joint interface of 2 x 4 bonded elements (the flat_joint_rock workload's), 1024 of
// them in turn (512 KB of elements), each loaded in compression, shear, bending and twisting well
// below its strengths. Arg: 2 the whole step eight interfaces at a time in lanes (step_lanes:
// geometry, frame, elements and the forces on both grains, the interface kernel's path where the
// CPU has AVX-512; items are interfaces), 1 each interface's frame alone and the elements eight
// at a time (step_elements8), 0 one at a time (the scalar kernel).
void BM_FlatJointEvaluate(benchmark::State& state) {
  FlatJoint::Params p;
  p.emod = 2e9;
  p.krat = 2.0;
  p.fric = 0.5;
  p.tan_fa = 0.5;
  FlatJoint::make_shapes(p);
  Rng rng(6);
  constexpr std::size_t kN = 1024;
  std::vector<FlatJoint::State> st;
  std::vector<InterfaceGeom> g(kN);
  for (std::size_t k = 0; k < kN; ++k) {
    const Vec3 n = Vec3(rng.normal(), rng.normal(), rng.normal()).normalized();
    st.push_back(FlatJoint::make_state(p, 1e-3, n, kFjBonded, 0.0, 1e12, 1e12));
    g[k].n = n;
    g[k].gap = -1e-7;
    g[k].v_rel = 1e-3 * Vec3(rng.normal(), rng.normal(), rng.normal());
    g[k].w_rel = Vec3(rng.normal(), rng.normal(), rng.normal());
    g[k].r_i = g[k].r_j = 1e-3;
    g[k].dt = 1e-8;
    g[k].dim = 3;
    g[k].spin_n = 0.5 * g[k].w_rel.dot(n);
  }
  std::size_t i = 0;
  if (state.range(0) == 2) {  // the grains of interface k: 2k and 2k + 1, touching along its normal
    if (!FlatJoint::batches()) {
      state.SkipWithError("this CPU has no AVX-512");
      return;
    }
    std::vector<Vec3> x(2 * kN), v(2 * kN), w(2 * kN);
    std::vector<Real> r(2 * kN, 1e-3);
    Vec3 shifts[27];
    for (Vec3& sh : shifts) sh.setZero();
    for (std::size_t k = 0; k < kN; ++k) {
      x[2 * k] = Vec3::Zero();
      x[2 * k + 1] = (2e-3 + g[k].gap) * g[k].n;
      v[2 * k] = Vec3::Zero();
      v[2 * k + 1] = g[k].v_rel;
      w[2 * k] = Vec3::Zero();
      w[2 * k + 1] = g[k].w_rel;
    }
    const FlatJoint::Grains grains{x[0].data(), v[0].data(), w[0].data(), r.data(), shifts[0].data(), 1e-8, 3};
    constexpr std::size_t kL = FlatJoint::kLanes;
    for (auto _ : state) {
      const std::size_t k0 = (i * kL) & (kN - 1);
      std::uint32_t li[kL], lj[kL], img[kL];
      FlatJoint::State* ls[kL];
      FlatJoint::LaneResult out[kL];
      for (std::size_t q = 0; q < kL; ++q) {
        li[q] = static_cast<std::uint32_t>(2 * (k0 + q));
        lj[q] = li[q] + 1;
        img[q] = 0;
        ls[q] = &st[k0 + q];
      }
      const unsigned taken = FlatJoint::step_lanes(p, grains, li, lj, img, ls, kL, out);
      for (std::size_t q = 0; q < kL; ++q) {
        auto res = FlatJoint::finish(st[k0 + q], out[q].sums, out[q].gap);
        benchmark::DoNotOptimize(res);
      }
      benchmark::DoNotOptimize(taken);
      ++i;
    }
    state.SetItemsProcessed(state.iterations() * kL);
    return;
  }
  if (state.range(0) == 1) {  // eight interfaces at a time, one per lane, as the interface kernel steps them
    constexpr std::size_t kL = FlatJoint::kLanes;
    for (auto _ : state) {
      const std::size_t k0 = (i * kL) & (kN - 1);
      FlatJoint::StepFrame f[kL];
      FlatJoint::Element* el[kL];
      FlatJoint::ElementSums sums[kL];
      for (std::size_t q = 0; q < kL; ++q) {
        FlatJoint::step_frame(p, st[k0 + q], g[k0 + q], f[q]);
        el[q] = st[k0 + q].el.data();
      }
      FlatJoint::step_elements8(f, p, el, kL, sums);
      for (std::size_t q = 0; q < kL; ++q) {
        auto r = FlatJoint::finish(st[k0 + q], sums[q], g[k0 + q].gap);
        benchmark::DoNotOptimize(r);
      }
      ++i;
    }
    state.SetItemsProcessed(state.iterations() * kL);
    return;
  }
  for (auto _ : state) {
    const std::size_t k = i & (kN - 1);
    auto r = FlatJoint::evaluate(p, st[k], g[k]);
    benchmark::DoNotOptimize(r);
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FlatJointEvaluate)->Arg(2)->Arg(1)->Arg(0);

// The spring bond of Eq. 1 as written (divisions) and as the bond kernel evaluates it.
template <bool kFast>
void BM_SpringBond(benchmark::State& state) {
  const SpringBond::Params p{1.0, 0.5, 0.5, 0.1};
  Rng rng(4);
  std::vector<Real> r(1024), vn(1024);
  for (int i = 0; i < 1024; ++i) {
    r[i] = rng.uniform(0.9, 1.1);
    vn[i] = 0.01 * rng.normal();
  }
  std::vector<SpringBond::State> st(1024, SpringBond::State{1.0, 1.0, 0});
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i & 1023;
    Real f;
    if constexpr (kFast) f = SpringBond::evaluate_fast(p, st[k], r[k], 1.0 / r[k], vn[k], 0.05);
    else f = SpringBond::evaluate(p, st[k], r[k], vn[k], 0.05);
    benchmark::DoNotOptimize(f);
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SpringBond<false>)->Name("BM_SpringBondReference");
BENCHMARK(BM_SpringBond<true>)->Name("BM_SpringBondFast");

// One step of a bulk spring network (seed 001: 64% packing, bonds within 1.5 d), the whole
// engine: bonds, pair list of bonded neighbours, gather, integration, stress.
void BM_SpringNetworkStep(benchmark::State& state) {
  SpringNetworkSpec spec;
  spec.particles = static_cast<std::size_t>(state.range(0));
  spec.bond = {SpringBond::Params{1.0, 0.5, 0.5, 0.1}, SpringBond::Params{1.0, 0.5, 0.5, 0.1},
               SpringBond::Params{10.0, 1e9, 1e9, 0.1}};
  spec.pair = {SpringPair::Params{1.0, 0.1}, SpringPair::Params{1.0, 0.1}, SpringPair::Params{1.0, 0.1}};
  Rng rng(1);
  SpringNetworkInfo info;
  System s = make_spring_network(spec, rng, info);
  s.integration.dt = 0.05;
  s.box.strain_rate = Vec3(1e-4, 1e-4, -2e-4);
  s.build_neighbors();
  s.start();
  for (auto _ : state) s.advance();
  state.SetItemsProcessed(state.iterations() * s.particles.size());  // particle-steps
  state.counters["bonds_per_particle"] = info.bonds_per_particle;
}
BENCHMARK(BM_SpringNetworkStep)->Arg(4000)->Arg(32000)->Unit(benchmark::kMillisecond);

void BM_NeighborBuild(benchmark::State& state) {
  System s = packing(static_cast<int>(state.range(0)));
  CellGrid grid;
  PairList list;
  const Real skin = s.neighbor.skin;
  for (auto _ : state) {
    grid.build(s.particles.x, s.box, 1e-3 + skin);
    list.build(s.particles.x, s.particles.radius, s.box, grid, skin);
    benchmark::DoNotOptimize(list.j.data());
  }
  state.SetItemsProcessed(state.iterations() * s.particles.size());
}
BENCHMARK(BM_NeighborBuild)->Arg(20)->Arg(46)->Unit(benchmark::kMillisecond);

// The whole neighbour rebuild of the granular_linear packing of side^3 particles, 60 steps into
// its run (contacts with shear histories to carry over): binning, the pair list, the histories
// found again, the wall candidates; every 20th build also sorts the particles (Morton order), as
// in a run. 46: 97 336 particles; 100: 10^6.
void BM_Rebuild(benchmark::State& state) {
  System s = packing(static_cast<int>(state.range(0)));
  s.start();
  for (int k = 0; k < 60; ++k) s.advance();
  for (auto _ : state) s.build_neighbors();
  state.SetItemsProcessed(state.iterations() * s.particles.size());
}
BENCHMARK(BM_Rebuild)->Arg(46)->Arg(100)->Unit(benchmark::kMillisecond);

// A step of the granular_linear packing of side^3 particles (8000: in cache; 97 336). Second
// argument: 1 the linear contacts 8 pairs at a time where the CPU has AVX-512, 0 the scalar loop
// (the same results).
void BM_Step(benchmark::State& state) {
  System s = packing(static_cast<int>(state.range(0)));
  s.vector_pairs = state.range(1) != 0;
  s.start();
  for (auto _ : state) s.advance();
  state.SetItemsProcessed(state.iterations() * s.particles.size());  // particle-steps
}
BENCHMARK(BM_Step)->Args({20, 1})->Args({20, 0})->Args({46, 1})->Args({46, 0})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
