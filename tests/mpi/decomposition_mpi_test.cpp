// One part of a decomposed spring network per MPI rank (src/parallel/rank_decomposition.hpp,
// docs/mpi.md), run by CTest under `mpirun -np 2` (2 OpenMP threads per rank: hybrid) and
// `mpirun -np 3 --oversubscribe`: every rank's part evolves bit for bit as the same part of the
// in-process Decomposition, so the gathered system equals the in-process one exactly, and the
// single system to round-off, with the same breaks, each recorded once, every bond kept, and
// particles moving between ranks (some across the periodic boundary); and a walled block under
// unconfined compression, with contact histories, spins and platen loads.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <memory>

#include "app/mpi.hpp"
#include "decomposition_cases.hpp"
#include "parallel/rank_decomposition.hpp"

using namespace grainlab;
using namespace grainlab::testing;

namespace {
Communicator* g_comm = nullptr;
}

TEST(RankDecomposition, EachRankStepsItsPartAsInOneProcessWithTheSameBreaksEachRecordedOnce) {
  Communicator& comm = *g_comm;
  const int R = comm.size(), rank = comm.rank();
  const int steps = 1500;
  const Real margin = 0.05;
  std::int64_t periodic = 0;
  for (Loading loading : {Loading::Extension, Loading::PressureControlled}) {
    const char* name = loading == Loading::Extension ? "extension" : "pressure-controlled TXC";
    std::unique_ptr<System> start;
    System whole, in_process;
    Breaks ref, ref_parts;
    BondStore ref_aside;
    std::vector<std::pair<Vec3, Vec3>> ref_aside_x0;
    std::int64_t ref_migrations = 0;
    if (rank == 0) {  // the references: the single system, and the same parts in one process
      start = std::make_unique<System>(network(loading));
      whole = *start;
      ref = run_whole(whole, steps);
      Decomposition d(*start, R, margin);
      for (int k = 0; k < steps; ++k) {
        d.advance();
        for (const auto& b : d.take_breaks()) ref_parts.push_back(b);
      }
      in_process = d.gather();
      ref_aside = d.broken_aside();
      ref_aside_x0 = d.broken_aside_x0();
      ref_migrations = d.migrations();
    }
    RankDecomposition rd(comm, start.get(), margin, true);
    for (int k = 0; k < steps; ++k) rd.advance();
    const System g = rd.gather();
    const Breaks got = rd.gather_breaks();
    if (rank != 0) continue;
    ASSERT_GT(ref.size(), 20u) << name;
    ASSERT_EQ(g.particles.size(), whole.particles.size()) << name;
    ASSERT_EQ(g.bonds.size(), whole.bonds.size()) << name;  // every bond kept, once
    EXPECT_EQ(got, ref_parts) << name;
    EXPECT_EQ(got, ref) << name << ": the break sequence differs from the single system's";
    EXPECT_TRUE(positions(g) == positions(in_process))
        << name << ": not bit for bit the in-process decomposition (largest difference " << largest_difference(g, in_process) << ")";
    EXPECT_TRUE(g.box.lo == in_process.box.lo && g.box.hi == in_process.box.hi) << name;
    // The ranks move their particles, bonds and broken bonds among themselves at each
    // distribution: the same bonds in the same order and state, the same ones kept aside on
    // rank 0, the same particles changing part.
    EXPECT_TRUE(same_bonds(g, in_process)) << name << ": the bonds differ from the in-process decomposition's";
    EXPECT_TRUE(same_bonds_aside(rd.planner()->broken_aside(), ref_aside)) << name;
    EXPECT_TRUE(rd.planner()->broken_aside_x0() == ref_aside_x0) << name;
    if (R > 1) {
      EXPECT_GT(ref_aside.size(), 0u) << name << ": no broken bond was put aside";
    }
    EXPECT_EQ(rd.migrations(), ref_migrations) << name;
    const Real dx = largest_difference(g, whole), L = whole.box.length().x();
    if (R == 1) {
      EXPECT_EQ(dx, 0.0) << name;
    } else {
      EXPECT_LT(dx, 1e-9 * L) << name;
    }
    if (R > 1) {
      EXPECT_GE(rd.distributions(), 2) << name << ": no particle moved far enough to be redistributed";
      EXPECT_GT(rd.migrations(), 0) << name << ": no particle changed rank";
    }
    periodic += rd.periodic_migrations();
    std::printf("%s on %d rank(s): %lld distributions, %lld particles changed rank (%lld across the periodic boundary), "
                "%zu breaks, largest position difference from the single system %.3g (box %.3g)\n",
                name, R, static_cast<long long>(rd.distributions()), static_cast<long long>(rd.migrations()),
                static_cast<long long>(rd.periodic_migrations()), got.size(), dx, L);
  }
  if (rank == 0 && R > 1) {
    EXPECT_GT(periodic, 0) << "no particle changed rank as it went across a periodic boundary";
  }
}

TEST(RankDecomposition, AWalledBlockUnderUnconfinedCompressionStepsAsInOneProcess) {
  // Platens, frictional contacts with history, rotation and local damping (walled_block),
  // cemented by spring bonds and by parallel bonds: each rank's part as the in-process part bit
  // for bit, spins and platen loads included; the single system to round-off, with the same
  // bond and interface breaks.
  Communicator& comm = *g_comm;
  const int R = comm.size(), rank = comm.rank();
  const int steps = 1500;
  const Real margin = 0.125;
  for (Cement cement : {Cement::Springs, Cement::ParallelBonds}) {
    const char* name = cement == Cement::Springs ? "spring bonds" : "parallel bonds";
    std::unique_ptr<System> start;
    System whole, in_process;
    Breaks ref, ref_parts;
    std::vector<InterfaceBreakRecord> ref_interfaces, ref_interfaces_parts;
    std::vector<std::pair<Vec3, Vec3>> ref_loads;
    std::int64_t ref_migrations = 0;
    if (rank == 0) {
      start = std::make_unique<System>(walled_block(cement));
      whole = *start;
      ref = run_whole(whole, steps, &ref_interfaces);
      Decomposition d(*start, R, margin);
      for (int k = 0; k < steps; ++k) {
        d.advance();
        for (const auto& b : d.take_breaks()) ref_parts.push_back(b);
        for (const auto& b : d.take_interface_breaks()) ref_interfaces_parts.push_back(b);
      }
      std::sort(ref_interfaces_parts.begin(), ref_interfaces_parts.end());
      in_process = d.gather();
      ref_loads = d.wall_loads();
      ref_migrations = d.migrations();
    }
    RankDecomposition rd(comm, start.get(), margin, true);
    if (rank == 0) {
      for (std::size_t k = 0; k < 2; ++k) EXPECT_EQ(rd.wall_loads()[k].first, start->walls[k].force) << name << ", before the first step";
    }
    for (int k = 0; k < steps; ++k) rd.advance();
    const auto loads = rd.wall_loads();  // on every rank
    const System g = rd.gather();
    const Breaks got = rd.gather_breaks();
    const std::vector<InterfaceBreakRecord> got_interfaces = rd.gather_interface_breaks();
    if (rank != 0) continue;
    ASSERT_GT(ref.size() + ref_interfaces.size(), 20u) << name;
    ASSERT_EQ(g.particles.size(), whole.particles.size()) << name;
    ASSERT_EQ(g.bonds.size(), whole.bonds.size()) << name;
    ASSERT_EQ(g.interface_count(), whole.interface_count()) << name;
    EXPECT_EQ(got, ref_parts) << name;
    EXPECT_EQ(got, ref) << name << ": the break sequence differs from the single system's";
    EXPECT_EQ(got_interfaces, ref_interfaces_parts) << name;
    EXPECT_EQ(got_interfaces, ref_interfaces) << name << ": the interface breaks differ from the single system's";
    EXPECT_TRUE(positions(g) == positions(in_process))
        << name << ": not bit for bit the in-process decomposition (largest difference " << largest_difference(g, in_process) << ")";
    EXPECT_TRUE(same_bonds(g, in_process)) << name;
    EXPECT_EQ(rd.migrations(), ref_migrations) << name;
    bool spins = true;
    for (std::size_t k = 0; k < g.particles.size(); ++k)
      spins = spins && g.particles.w[k] == in_process.particles.w[in_process.index_of_gid()[g.particles.gid[k]]];
    EXPECT_TRUE(spins) << name << ": spins differ from the in-process decomposition";
    ASSERT_EQ(loads.size(), 2u);
    for (std::size_t k = 0; k < 2; ++k) {
      EXPECT_EQ(loads[k].first, ref_loads[k].first) << name << ", wall " << k;
      EXPECT_EQ(g.walls[k].force, ref_loads[k].first) << name << ", wall " << k;
      EXPECT_LT((loads[k].first - whole.walls[k].force).norm(), 1e-9 * whole.walls[k].force.norm()) << name << ", wall " << k;
    }
    const Real dx = largest_difference(g, whole);
    if (R == 1) {
      EXPECT_EQ(dx, 0.0) << name;
    } else {
      EXPECT_LT(dx, 1e-9 * whole.box.length().z()) << name;
    }
    if (R > 1) {
      EXPECT_GE(rd.distributions(), 2) << name << ": no particle moved far enough to be redistributed";
    }
    std::printf("walled block, %s, on %d rank(s): %lld distributions, %lld particles changed rank, %zu bond and %zu interface "
                "breaks, platen load %.6g (single system %.6g), largest position difference from the single system %.3g\n",
                name, R, static_cast<long long>(rd.distributions()), static_cast<long long>(rd.migrations()), got.size(),
                got_interfaces.size(), loads[1].first.z(), whole.walls[1].force.z(), dx);
  }
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  MpiSession session(&argc, &argv);
  const std::unique_ptr<Communicator> comm = mpi_communicator(session);
  if (!comm) {
    std::fprintf(stderr, "grainlab_mpi_tests: run it under mpirun (CTest does)\n");
    return 2;
  }
  g_comm = comm.get();
  ::testing::TestEventListeners& listeners = ::testing::UnitTest::GetInstance()->listeners();
  if (session.rank() != 0) delete listeners.Release(listeners.default_result_printer());
  int rc = RUN_ALL_TESTS(), worst = 0;
  MPI_Allreduce(&rc, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  return worst;
}
