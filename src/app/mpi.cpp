#include "app/mpi.hpp"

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

}  // namespace grainlab
