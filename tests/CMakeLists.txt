find_package(GTest REQUIRED)
file(GLOB GRAINLAB_TEST_SOURCES CONFIGURE_DEPENDS *.cpp)
list(REMOVE_ITEM GRAINLAB_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/mpi_run_test.cpp)
add_executable(grainlab_tests ${GRAINLAB_TEST_SOURCES})
target_link_libraries(grainlab_tests PRIVATE grainlab_lib GTest::gtest GTest::gtest_main)
target_compile_definitions(grainlab_tests PRIVATE GRAINLAB_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  GRAINLAB_BINARY="$<TARGET_FILE:grainlab>")
add_dependencies(grainlab_tests grainlab)
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(grainlab_tests PRIVATE GRAINLAB_MPIRUN="${MPIEXEC_EXECUTABLE}")
endif()
include(GoogleTest)
# CTest runs the tests -j(cores) at once, and many of them run OpenMP teams of (cores) threads:
# libgomp's default of spinning at a barrier then makes two such tests on two cores wait on each
# other's spinning threads (two decomposition tests under ASan: 187 s side by side, against 64 s
# with passive waiting and 79 s one after the other). Threads that sleep at barriers cost a
# lone test about 20% and save CI from timeouts.
set(GRAINLAB_TEST_ENV "OMP_WAIT_POLICY=PASSIVE")
gtest_discover_tests(grainlab_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
  ENVIRONMENT "${GRAINLAB_TEST_ENV}")

# `grainlab run` under mpirun against one process (mpi_run_test.cpp): each test starts several
# mpirun jobs of 2 and 3 ranks, whose ranks poll while they wait; run alone (RUN_SERIAL) so that
# no other test shares the two cores with them.
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  add_executable(grainlab_mpi_run_tests mpi_run_test.cpp)
  target_link_libraries(grainlab_mpi_run_tests PRIVATE grainlab_lib GTest::gtest GTest::gtest_main)
  target_compile_definitions(grainlab_mpi_run_tests PRIVATE GRAINLAB_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    GRAINLAB_BINARY="$<TARGET_FILE:grainlab>" GRAINLAB_MPIRUN="${MPIEXEC_EXECUTABLE}")
  add_dependencies(grainlab_mpi_run_tests grainlab)
  gtest_discover_tests(grainlab_mpi_run_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE
    ENVIRONMENT "${GRAINLAB_TEST_ENV}")
endif()

# One specimen decomposed over MPI ranks (tests/mpi): its own executable, which links MPI (the
# library never does), run under mpirun on 2 ranks of 2 OpenMP threads each and on 3 ranks
# oversubscribed, loopback and shared memory only.
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  add_executable(grainlab_mpi_tests mpi/decomposition_mpi_test.cpp ${CMAKE_SOURCE_DIR}/src/app/mpi.cpp)
  target_include_directories(grainlab_mpi_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(grainlab_mpi_tests PRIVATE grainlab_lib GTest::gtest MPI::MPI_CXX)
  target_compile_definitions(grainlab_mpi_tests PRIVATE GRAINLAB_WITH_MPI=1)
  set(GRAINLAB_MPI_ENV "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_btl=self,vader")
  add_test(NAME RankDecomposition.TwoRanksOfTwoThreads
    COMMAND ${MPIEXEC_EXECUTABLE} -np 2 --oversubscribe $<TARGET_FILE:grainlab_mpi_tests>)
  set_tests_properties(RankDecomposition.TwoRanksOfTwoThreads PROPERTIES TIMEOUT 600
    ENVIRONMENT "${GRAINLAB_MPI_ENV};${GRAINLAB_TEST_ENV};OMP_NUM_THREADS=2")
  add_test(NAME RankDecomposition.ThreeRanksOversubscribed
    COMMAND ${MPIEXEC_EXECUTABLE} -np 3 --oversubscribe $<TARGET_FILE:grainlab_mpi_tests>)
  set_tests_properties(RankDecomposition.ThreeRanksOversubscribed PROPERTIES TIMEOUT 600
    ENVIRONMENT "${GRAINLAB_MPI_ENV};${GRAINLAB_TEST_ENV};OMP_NUM_THREADS=1")
endif()
