#include "app/bench.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "genesis/generate.hpp"
#include "genesis/material.hpp"
#include "genesis/rock_block.hpp"
#include "core/archive.hpp"
#include "grainlab/version.hpp"
#include "io/checkpoint.hpp"
#include "io/lammps_data.hpp"
#include "io/scenario.hpp"
#include "lab/compaction_run.hpp"
#include "lab/outputs.hpp"
#include "lab/triaxial.hpp"
#include "parallel/rank_decomposition.hpp"
#include "physics/system.hpp"

namespace grainlab {

namespace {

using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The resident set now and its high-water mark since the last reset_rss_peak() (Linux's VmRSS and
// VmHWM of /proc/self/status; 0 where the file or the field is missing), in bytes.
double rss_field(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t n = std::strlen(field);
  while (std::getline(in, line))
    if (line.compare(0, n, field) == 0) return 1024.0 * std::atof(line.c_str() + n + 1);
  return 0.0;
}
// Starts the high-water mark again from the resident set now (Linux: "5" to /proc/self/clear_refs).
void reset_rss_peak() { std::ofstream("/proc/self/clear_refs") << "5"; }

// The bits of the state a step leaves: each particle's position, velocity and spin, in global-id
// order (so a change of the particles' order does not change it), through the checkpoint format's
// checksum. Two builds that give the same digest stepped the workload to the same bits.
std::uint64_t state_digest(const System& sys) {
  const ParticleStore& P = sys.particles;
  std::vector<std::uint32_t> order(P.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return P.gid[a] < P.gid[b]; });
  Checksum64 sum;
  for (const std::uint32_t i : order) {
    sum.update(reinterpret_cast<const char*>(P.x[i].data()), sizeof(Vec3));
    sum.update(reinterpret_cast<const char*>(P.v[i].data()), sizeof(Vec3));
    if (P.rotational) sum.update(reinterpret_cast<const char*>(P.w[i].data()), sizeof(Vec3));
  }
  return sum.value();
}

// Dense granular packing with linear contacts in a periodic box under slow isotropic
// compression (genesis/generate.hpp: dense_cubic_packing).
System granular_linear(long n) {
  const int side = std::max(4, static_cast<int>(std::lround(std::cbrt(static_cast<double>(n)))));
  System sys = dense_cubic_packing(side, 1e-3, 10000);
  sys.box.strain_rate = Vec3::Constant(-0.5);  // 1/s
  return sys;
}

// The spring network of seed 001 (bulk binder, elastic_strong bonds) made by grainlab's genesis
// or read from a LAMMPS data file, loaded in periodic triaxial compression at constant mean
// pressure (Eq. 4-5) with dt = 0.05 tau: the workload of issue 6's LAMMPS figures.
System spring_network(long n, const std::string& data_file, const std::string& write_data, const std::array<int, 3>& copies) {
  std::string text = fmt::format(
      "[scenario]\nname = \"bench_spring_network\"\nunits = \"reduced\"\nseed = 1\n"
      "[spring_network]\nparticles = {}\nmaterial = \"elastic_strong\"\nreplicate = [{}, {}, {}]\n{}"
      "[triaxial]\nmode = \"TXC\"\n[integration]\ndt = 0.05\n",
      std::max(2L, n), copies[0], copies[1], copies[2],
      data_file.empty() ? std::string() : fmt::format("data_file = \"{}\"\n", data_file));
  const Scenario sc = parse_scenario(text, "bench spring_network");
  SpringNetworkInfo info;
  const auto t0 = Clock::now();
  Prepared p = prepare_spring_network(sc, &info);
  if (data_file.empty())
    fmt::print("genesis: packing {} FIRE iterations (max overlap {:.3g} d), {:.2f} bonds per particle, {:.2f} s\n",
               info.packing.iterations, info.packing.max_overlap, info.bonds_per_particle, seconds(t0, Clock::now()));
  fmt::print("bonds: {:.3f} groups of {} a particle for the bond kernel, {} particles evaluate more than {}, "
             "{} bonds evaluated by the end of the higher gid\n",
             info.bond_ends.groups_per_particle(), kBondLanes, info.bond_ends.over, kBondLanes, info.bond_ends.reversed);
  System sys = std::move(p.system);
  if (!write_data.empty()) write_lammps_data(write_data, to_lammps_data(sys, "grainlab bench spring_network"));
  sys.box.strain_rate = triaxial_rates("TXC", 1e-4);
  sys.pressure_control = {true, 0.0, 1e-3};
  return sys;
}

// STREAM-like triad a = b + s c over arrays far larger than the caches: the machine's sustainable
// memory bandwidth, the denominator of every roofline bound in docs/performance.md.
int bandwidth(long n_doubles, int repeats) {
  const std::size_t n = static_cast<std::size_t>(std::max(1L << 20, n_doubles));
  std::vector<double> a(n), b(n), c(n);
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    a[i] = 0.0;
    b[i] = 1.0;
    c[i] = 2.0;
  }
  std::vector<double> triad, copy;
  for (int r = 0; r < repeats; ++r) {
    auto t0 = Clock::now();
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) a[i] = b[i] + 0.5 * c[i];
    auto t1 = Clock::now();
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) c[i] = a[i];
    auto t2 = Clock::now();
    triad.push_back(3.0 * 8.0 * n / seconds(t0, t1));  // read b, c; write a
    copy.push_back(2.0 * 8.0 * n / seconds(t1, t2));
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  fmt::print("arrays of {} doubles ({:.0f} MiB each), {} repeats, {} thread(s)\n", n, 8.0 * n / (1 << 20), repeats,
             omp_get_max_threads());
  fmt::print("triad_bytes_per_s={:.4g} copy_bytes_per_s={:.4g} (medians; write-allocate traffic not counted)\n",
             median(triad), median(copy));
  return 0;
}

// soft_grains: a u-PSD SVE of deformable grains (seed 002; lab/compaction_run.hpp) of about n
// nodes, compacted to Delta_bar = 0.1 and roughly relaxed; then `steps` FIRE iterations (one force
// evaluation each: the triangles, the node-segment contacts and their friction) are timed. A
// particle here is a node.
int soft_grains(long n, long steps) {
  const auto t0 = Clock::now();
  SoftGrainsSpec sg;  // u-PSD, nu = 0.495, 6 rings: 127 nodes per mean grain
  const Real r_mean = 0.5 * (sg.r_min + sg.r_max), per_grain = 127.0;
  sg.sve_size = std::max(4.0 * sg.r_max, std::sqrt(static_cast<Real>(n) / per_grain * kPi * r_mean * r_mean / sg.packing_fraction));
  sg.sve_samples = 200;
  GrainAssembly a = make_soft_assembly(sg, 1, nullptr);
  const Real L0 = a.Ly;
  for (int k = 1; k <= 5; ++k) {  // roughly relaxed: the timed loop needs the contacts, not equilibrium
    a.compress_to(L0 * (1.0 - 0.02 * k));
    a.relax(1e-4 * sg.E * r_mean, 20000);
  }
  const std::size_t np = a.nodes();
  const auto t_setup = Clock::now();
  fmt::print("workload soft_grains: {} grains, {} nodes, {} triangles, cell {:.4g} m compacted to Delta_bar 0.1 (psi {:.4f}), "
             "{} contacts, set-up {:.2f} s\n",
             a.grains.size(), np, a.tri.size(), L0, a.packing_fraction(), a.contacts, seconds(t0, t_setup));
  a.relax(0.0, static_cast<int>(std::max(10L, steps / 10)));  // warm-up (tol 0: every iteration runs)
  const auto t1 = Clock::now();
  const FireResult res = a.relax(0.0, static_cast<int>(steps));
  const auto t2 = Clock::now();
  const double loop = seconds(t1, t2), whole = seconds(t0, t2);
  fmt::print("loop {:.3f} s ({:.1f} ns per node-iteration), {} iterations, {} contacts, whole process {:.3f} s\n", loop,
             1e9 * loop / (static_cast<double>(np) * res.iterations), res.iterations, a.contacts, whole);
  fmt::print("particle_steps_per_s={:.6g} particles={} steps={} threads={} bytes_per_particle={:.0f}\n",
             static_cast<double>(np) * res.iterations / loop, np, res.iterations, 1, peak_rss_bytes() / np);
  return 0;
}

// The workloads of System::advance, by name, and their default step counts.
System particle_workload(const BenchOptions& opt, long& steps, const std::string& write_data) {
  if (opt.replicate != std::array<int, 3>{1, 1, 1} && opt.name != "spring_network")
    throw InputError(Diagnostic{"", 0, 0, "bench --replicate", opt.name, "only the spring_network workload is replicated"});
  if (!opt.data_file.empty() && opt.name != "spring_network")
    throw InputError(Diagnostic{opt.data_file, 0, 0, "bench --data", opt.data_file,
                                "a LAMMPS data file is read only by the spring_network workload"});
  steps = opt.steps;
  const long n = opt.n > 0 ? opt.n : 100000;
  System sys;
  if (opt.name == "granular_linear") {
    sys = granular_linear(n);
  } else if (opt.name == "spring_network") {
    sys = spring_network(n, opt.data_file, write_data, opt.replicate);
  } else if (opt.name == "bonded_rock") {
    sys = make_rock_block(n, MaterialType::ParallelBonded);
  } else if (opt.name == "flat_joint_rock") {
    sys = make_rock_block(n, MaterialType::FlatJointed);
    if (steps <= 0) steps = 500;
  } else {
    throw InputError(Diagnostic{"", 0, 0, "bench NAME", opt.name,
                                "unknown workload; available: spring_network, bonded_rock, flat_joint_rock, "
                                "granular_linear, soft_grains, bandwidth"});
  }
  if (steps <= 0) steps = 1000;
  sys.vector_bonds = !opt.scalar_bonds;
  sys.vector_pairs = !opt.scalar_pairs;
  return sys;
}

}  // namespace

int run_bench(const BenchOptions& opt) {
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  const auto t0 = Clock::now();
  if (opt.name == "bandwidth") return bandwidth(opt.n > 0 ? opt.n : (1L << 26), opt.steps > 0 ? opt.steps : 10);
  if (opt.name == "soft_grains") return soft_grains(opt.n > 0 ? opt.n : 10000, opt.steps > 0 ? opt.steps : 2000);
  long steps = 0;
  System sys = particle_workload(opt, steps, opt.write_data);
  const std::size_t np = sys.particles.size();
  const auto t_setup = Clock::now();
  fmt::print("workload {}: {} particles, {} bonds, {} interfaces, {} candidate pairs, dt = {:.4g}, {} thread(s), "
             "set-up {:.2f} s\n",
             opt.name, np, sys.bonds.size(), sys.interface_count(), sys.pair_list().pairs(), sys.integration.dt,
             omp_get_max_threads(), seconds(t0, t_setup));
  sys.start();
  const long warm = std::max(10L, steps / 10);
  for (long s = 0; s < warm; ++s) sys.advance();
  const auto t1 = Clock::now();
  const auto builds0 = sys.neighbor_builds();
  const KernelUsage k1 = kernel_usage();
  for (long s = 0; s < steps; ++s) sys.advance();
  const auto t2 = Clock::now();
  const KernelUsage k2 = kernel_usage();
  const double loop = seconds(t1, t2);
  const double whole = seconds(t0, t2);
  const ContactStats cs = sys.contact_stats();
  fmt::print("contacts {} ({:.2f} per particle), bonds intact {}, neighbour builds in the loop {}, "
             "engine memory {:.0f} B/particle\n",
             cs.particle_contacts, 2.0 * cs.particle_contacts / np, sys.bonds.intact(), sys.neighbor_builds() - builds0,
             static_cast<double>(sys.memory_bytes()) / np);
  fmt::print("state digest {:016x} (positions, velocities and spins by global id after the loop)\n", state_digest(sys));
  fmt::print("loop {:.3f} s ({:.1f} ns per particle-step), whole process {:.3f} s ({:.4g} particle-steps/s including "
             "set-up and warm-up)\n",
             loop, 1e9 * loop / (static_cast<double>(np) * steps), whole, static_cast<double>(np) * (steps + warm) / whole);
  // Fresh memory touched in the loop (a neighbour build's new arrays): each page is faulted in
  // and cleared by the kernel.
  fmt::print("loop page faults {} ({:.1f} B a particle-step), kernel time in the loop {:.3f} s\n",
             k2.minor_faults - k1.minor_faults,
             static_cast<double>(k2.minor_faults - k1.minor_faults) * static_cast<double>(::sysconf(_SC_PAGESIZE)) /
                 (static_cast<double>(np) * static_cast<double>(steps)),
             k2.system_s - k1.system_s);
  if (!opt.checkpoint.empty()) {
    // The system section of a checkpoint (what a run's checkpoint adds is its curve so far):
    // written atomically (streamed, temporary file, fsync, rename), then read back, verified and
    // restored into a new system.
    const auto c0 = Clock::now();
    write_checkpoint(opt.checkpoint, {kVersion, kGitRevision, "bench " + opt.name, "bench", 0, sys.step, sys.time, omp_get_max_threads()},
                     sys, "", "");
    const auto c1 = Clock::now();
    const Checkpoint back = read_checkpoint(opt.checkpoint);
    const auto c2 = Clock::now();
    System restored;
    ByteReader r(back.system_bytes().data(), back.system_bytes().size(), opt.checkpoint);
    restored.load_state(r);
    const auto c3 = Clock::now();
    const double bytes = static_cast<double>(std::filesystem::file_size(opt.checkpoint));
    fmt::print("checkpoint {}: {:.0f} bytes ({:.0f} B/particle); written and synced in {:.3f} s ({:.2f} GB/s); read and "
               "verified in {:.3f} s, restored in {:.3f} s\n",
               opt.checkpoint, bytes, bytes / np, seconds(c0, c1), bytes / 1e9 / seconds(c0, c1), seconds(c1, c2),
               seconds(c2, c3));
  }
  fmt::print("particle_steps_per_s={:.6g} particles={} steps={} threads={} bytes_per_particle={:.0f}\n",
             static_cast<double>(np) * steps / loop, np, steps, omp_get_max_threads(), peak_rss_bytes() / np);
  return 0;
}

int run_bench_ranks(const BenchOptions& opt, Communicator& comm) {
  if (opt.name == "soft_grains" || opt.name == "bandwidth")
    throw InputError(Diagnostic{"mpirun", 0, 0, "bench NAME", opt.name,
                                "on more than one rank the particle workloads run (spring_network, bonded_rock, flat_joint_rock, "
                                "granular_linear: one specimen decomposed over the ranks, docs/mpi.md)"});
  if (!opt.checkpoint.empty() || !opt.write_data.empty())
    throw InputError(Diagnostic{"mpirun", 0, 0, "bench", "", "--checkpoint and --write-data are for one process"});
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  const int rank = comm.rank(), R = comm.size();
  const auto t0 = Clock::now();
  long steps = 0;
  std::unique_ptr<System> whole;
  Real margin = 0.0;
  if (rank == 0) {
    whole = std::make_unique<System>(particle_workload(opt, steps, ""));
    whole->start();
    margin = decomposition_margin(*whole);
  }
  margin = comm.allgather({margin})[0];
  steps = static_cast<long>(comm.allgather({static_cast<double>(steps)})[0]);
  RankDecomposition dec(comm, whole.get(), margin, true);
  double np = 0.0;
  for (double v : comm.allgather({static_cast<double>(dec.owned())})) np += v;
  if (whole) {
    fmt::print("workload {} on {} ranks: {:.0f} particles, {} bonds, {} interfaces, {} walls, dt = {:.4g}, {} thread(s) per rank, "
               "margin {:.3g}, halo {:.3g}, set-up {:.2f} s\n",
               opt.name, R, np, whole->bonds.size(), whole->interface_count(), whole->walls.size(), whole->integration.dt,
               omp_get_max_threads(), margin, dec.halo(), seconds(t0, Clock::now()));
    whole.reset();
  }
  const long warm = std::max(10L, steps / 10);
  for (long k = 0; k < warm; ++k) dec.advance();
  const std::int64_t dist0 = dec.distributions();
  comm.allgather({0.0});  // all ranks start the clock together
  const auto t1 = Clock::now();
  for (long k = 0; k < steps; ++k) dec.advance();
  comm.allgather({0.0});
  const auto t2 = Clock::now();
  const double loop = seconds(t1, t2);
  const std::size_t breaks = dec.gather_breaks().size() + dec.gather_interface_breaks().size();
  // The specimen's state at the end (collective, alike on every rank): the pressure of a box
  // that tracks its stress, the normal loads of the walls.
  std::string state;
  if (dec.part().track_stress) state = fmt::format(", pressure {:.4g}", -dec.stress().trace() / 3.0);
  if (!dec.part().walls.empty()) {
    const auto loads = dec.wall_loads();
    state += ", wall normal loads";
    for (std::size_t k = 0; k < loads.size(); ++k) state += fmt::format(" {:.4g}", -loads[k].first.dot(dec.part().walls[k].normal));
  }
  const std::vector<double> owned = comm.allgather({static_cast<double>(dec.owned())});
  const std::vector<double> ghosts = comm.allgather({static_cast<double>(dec.ghosts())});
  const std::vector<double> engine = comm.allgather({static_cast<double>(dec.part().memory_bytes())});
  const std::vector<double> rss = comm.allgather({peak_rss_bytes()});
  // What a distribution costs: as a run does one when a particle has moved the margin (the
  // parts moved between the ranks, RankDecomposition::redistribute), with the memory it takes on
  // each rank, and as a checkpoint's re-cut does it (the whole gathered with its lists on rank 0,
  // a new decomposition).
  const std::int64_t loop_distributions = dec.distributions() - dist0;
  reset_rss_peak();
  const double rss_before = rss_field("VmRSS");
  comm.allgather({0.0});
  const auto t3 = Clock::now();
  dec.redistribute();
  comm.allgather({0.0});
  const auto t4 = Clock::now();
  const std::vector<double> dist_rss = comm.allgather({rss_before, rss_field("VmHWM")});
  {
    System w = dec.gather();
    RankDecomposition again(comm, rank == 0 ? &w : nullptr, margin);
  }
  comm.allgather({0.0});
  const double distribution_s = seconds(t3, t4), recut_s = seconds(t4, Clock::now());

  if (rank == 0) {
    for (int r = 0; r < R; ++r)
      fmt::print("rank {}: {:.0f} own particles, {:.0f} ghosts, engine memory {:.0f} B per own particle, peak RSS {:.0f} B per own "
                 "particle\n",
                 r, owned[static_cast<std::size_t>(r)], ghosts[static_cast<std::size_t>(r)],
                 engine[static_cast<std::size_t>(r)] / owned[static_cast<std::size_t>(r)],
                 rss[static_cast<std::size_t>(r)] / owned[static_cast<std::size_t>(r)]);
    fmt::print("loop {:.3f} s ({:.1f} ns per particle-step), distributions in the loop {}, breaks since the start {}{}; "
               "one distribution (positions to rank 0, cut, parts moved between the ranks) {:.2f} s, a checkpoint's re-cut "
               "(the whole gathered on rank 0, decomposed anew) {:.2f} s\n",
               loop, 1e9 * loop / (np * steps), loop_distributions, breaks, state, distribution_s, recut_s);
    for (int r = 0; r < R; ++r)
      fmt::print("rank {}: resident set before the distribution {:.0f} B, its peak during it {:.0f} B per own particle\n", r,
                 dist_rss[2 * static_cast<std::size_t>(r)] / owned[static_cast<std::size_t>(r)],
                 dist_rss[2 * static_cast<std::size_t>(r) + 1] / owned[static_cast<std::size_t>(r)]);
    double engine_total = 0.0;
    for (double e : engine) engine_total += e;
    fmt::print("particle_steps_per_s={:.6g} particles={:.0f} steps={} threads={} ranks={} bytes_per_particle={:.0f} "
               "engine_bytes_per_particle={:.0f}\n",
               np * steps / loop, np, steps, omp_get_max_threads(), R, *std::max_element(rss.begin(), rss.end()) * R / np,
               engine_total / np);
  }
  return 0;
}

}  // namespace grainlab
