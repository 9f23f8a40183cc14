#include "app/mpi.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdlib>

#include "core/error.hpp"

#ifdef GRAINLAB_WITH_MPI
#include <mpi.h>
#endif

namespace grainlab {

int launched_ranks() {
  // OpenMPI's mpirun, then PMI and PMIx launchers (MPICH's hydra, Slurm's srun).
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"})
    if (const char* s = std::getenv(v)) {
      const int n = std::atoi(s);
      if (n > 0) return n;
    }
  return 1;
}

int launched_rank() {
  for (const char* v : {"OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"})
    if (const char* s = std::getenv(v)) return std::max(0, std::atoi(s));
  return 0;
}

MpiSession::MpiSession(int* argc, char*** argv) {
  const bool launched = std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
#ifdef GRAINLAB_WITH_MPI
  if (!launched) return;
  int provided = 0;
  // Only the main thread calls MPI (OpenMP threads never do).
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  active_ = true;
#else
  (void)argc;
  (void)argv;
  if (launched && launched_ranks() > 1)
    throw InputError(Diagnostic{"mpirun", 0, 0, "", "",
                                "this grainlab was built without MPI, so its ranks would each do the same work; build it with "
                                "MPI (install libopenmpi-dev, then cmake -DGRAINLAB_MPI=ON) or run without mpirun"});
#endif
}

MpiSession::~MpiSession() {
#ifdef GRAINLAB_WITH_MPI
  if (active_) MPI_Finalize();
#endif
}

void MpiSession::barrier() const {
#ifdef GRAINLAB_WITH_MPI
  if (active_) MPI_Barrier(MPI_COMM_WORLD);
#endif
}

void MpiSession::abort(int status) const {
#ifdef GRAINLAB_WITH_MPI
  if (active_ && size_ > 1) MPI_Abort(MPI_COMM_WORLD, status);
#endif
  std::exit(status);
}

#ifdef GRAINLAB_WITH_MPI
namespace {

// Messages of at most 1 GiB (MPI counts are ints), a length first.
constexpr std::size_t kChunk = std::size_t{1} << 30;
constexpr int kTagBytes = 71, kTagGhosts = 72, kTagAll = 73;

void send_bytes(const std::string& b, int dest) {
  std::uint64_t n = b.size();
  MPI_Send(&n, 1, MPI_UINT64_T, dest, kTagBytes, MPI_COMM_WORLD);
  for (std::size_t o = 0; o < b.size(); o += kChunk)
    MPI_Send(b.data() + o, static_cast<int>(std::min(kChunk, b.size() - o)), MPI_BYTE, dest, kTagBytes, MPI_COMM_WORLD);
}

std::string recv_bytes(int src) {
  std::uint64_t n = 0;
  MPI_Recv(&n, 1, MPI_UINT64_T, src, kTagBytes, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  std::string b(n, '\0');
  for (std::size_t o = 0; o < b.size(); o += kChunk)
    MPI_Recv(b.data() + o, static_cast<int>(std::min(kChunk, b.size() - o)), MPI_BYTE, src, kTagBytes, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
  return b;
}

class MpiCommunicator final : public Communicator {
 public:
  MpiCommunicator(int rank, int size) : rank_(rank), size_(size) {}
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  std::vector<double> allgather(const std::vector<double>& mine) override {
    std::vector<double> all(mine.size() * static_cast<std::size_t>(size_));
    MPI_Allgather(mine.data(), static_cast<int>(mine.size()), MPI_DOUBLE, all.data(), static_cast<int>(mine.size()), MPI_DOUBLE,
                  MPI_COMM_WORLD);
    return all;
  }

  std::vector<std::string> gather(std::string mine) override {
    if (rank_ != 0) {
      send_bytes(mine, 0);
      return {};
    }
    std::vector<std::string> all(static_cast<std::size_t>(size_));
    all[0] = std::move(mine);
    for (int r = 1; r < size_; ++r) all[static_cast<std::size_t>(r)] = recv_bytes(r);
    return all;
  }

  std::string scatter(std::vector<std::string> parts) override {
    if (rank_ != 0) return recv_bytes(0);
    for (int r = 1; r < size_; ++r) {
      send_bytes(parts[static_cast<std::size_t>(r)], r);
      std::string().swap(parts[static_cast<std::size_t>(r)]);
    }
    return std::move(parts[0]);
  }

  std::string broadcast(std::string bytes) override {
    std::uint64_t n = bytes.size();
    MPI_Bcast(&n, 1, MPI_UINT64_T, 0, MPI_COMM_WORLD);
    bytes.resize(n);
    for (std::size_t o = 0; o < bytes.size(); o += kChunk)
      MPI_Bcast(bytes.data() + o, static_cast<int>(std::min(kChunk, bytes.size() - o)), MPI_BYTE, 0, MPI_COMM_WORLD);
    return bytes;
  }

  std::vector<std::string> alltoall(std::vector<std::string> send) override {
    const std::size_t R = static_cast<std::size_t>(size_), me = static_cast<std::size_t>(rank_);
    std::vector<std::uint64_t> out_n(R), in_n(R);
    for (std::size_t q = 0; q < R; ++q) out_n[q] = send[q].size();
    MPI_Alltoall(out_n.data(), 1, MPI_UINT64_T, in_n.data(), 1, MPI_UINT64_T, MPI_COMM_WORLD);
    std::vector<std::string> recv(R);
    recv[me] = std::move(send[me]);
    requests_.clear();
    // Every message in pieces of at most kChunk, received into place as they come.
    for (std::size_t q = 0; q < R; ++q) {
      if (q == me) continue;
      recv[q].resize(in_n[q]);
      for (std::size_t o = 0; o < in_n[q]; o += kChunk) {
        requests_.emplace_back();
        MPI_Irecv(recv[q].data() + o, static_cast<int>(std::min(kChunk, in_n[q] - o)), MPI_BYTE, static_cast<int>(q), kTagAll,
                  MPI_COMM_WORLD, &requests_.back());
      }
    }
    for (std::size_t q = 0; q < R; ++q) {
      if (q == me) continue;
      for (std::size_t o = 0; o < send[q].size(); o += kChunk) {
        requests_.emplace_back();
        MPI_Isend(send[q].data() + o, static_cast<int>(std::min(kChunk, send[q].size() - o)), MPI_BYTE, static_cast<int>(q), kTagAll,
                  MPI_COMM_WORLD, &requests_.back());
      }
    }
    MPI_Waitall(static_cast<int>(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
    return recv;
  }

  void exchange(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) override {
    requests_.clear();
    for (int q = 0; q < size_; ++q) {
      auto& b = recv[static_cast<std::size_t>(q)];
      if (q == rank_ || b.empty()) continue;
      requests_.emplace_back();
      MPI_Irecv(b.data(), static_cast<int>(b.size()), MPI_DOUBLE, q, kTagGhosts, MPI_COMM_WORLD, &requests_.back());
    }
    for (int q = 0; q < size_; ++q) {
      const auto& b = send[static_cast<std::size_t>(q)];
      if (q == rank_ || b.empty()) continue;
      requests_.emplace_back();
      MPI_Isend(b.data(), static_cast<int>(b.size()), MPI_DOUBLE, q, kTagGhosts, MPI_COMM_WORLD, &requests_.back());
    }
    MPI_Waitall(static_cast<int>(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
  }

 private:
  int rank_, size_;
  std::vector<MPI_Request> requests_;
};

}  // namespace
#endif

std::unique_ptr<Communicator> mpi_communicator(const MpiSession& session) {
#ifdef GRAINLAB_WITH_MPI
  if (session.active()) return std::make_unique<MpiCommunicator>(session.rank(), session.size());
#endif
  (void)session;
  return nullptr;
}

}  // namespace grainlab
