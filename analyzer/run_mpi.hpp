// `vcmap run` under MPI (only in the -DVCMAP_MPI=ON build): rows distributed over the
// ranks (static blocks or a shared counter), each rank multi-threaded inside, all ranks
// writing the one output file through parallel HDF5 (outputs/mpi_writer.hpp).
#pragma once

#include <atomic>
#include <csignal>
#include <filesystem>
#include <string>

#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::cli {

/// True when a launcher started this process as an MPI rank (mpirun/mpiexec of Open MPI,
/// or Slurm's srun with PMI/PMIx): OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK is set.
bool launched_by_mpi();

struct MpiRunContext {
  const grid::Study* study = nullptr;
  const grid::Engine* engine = nullptr;
  out::StudySchema schema;
  out::WriterOptions writer_options;
  std::filesystem::path output;
  bool resume = false, force = false, quiet = false;
  int threads = 0;  ///< --threads; 0 = cores of the node / ranks on the node
  grid::Backend backend = grid::Backend::tbb;
  std::string distribution = "dynamic";
  double progress_interval = 5.0;
  std::string resume_cmd;
  std::atomic<bool>* stop = nullptr;            ///< set by SIGINT/SIGTERM
  volatile std::sig_atomic_t* signal = nullptr;  ///< the signal that set it
};

/// Runs the study on every rank; returns the exit code (same on every rank).
int run_study_mpi(MpiRunContext& c);

}  // namespace vcmap::cli
