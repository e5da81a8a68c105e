find_package(GTest REQUIRED)
include(GoogleTest)

# One test binary per area (STYLE): neb_add_test(<name> <label>...).
function(neb_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE nebula3d_core GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE NEB_BINARY_DIR="${CMAKE_BINARY_DIR}"
                             NEB_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARGN}" DISCOVERY_TIMEOUT 60)
endfunction()

neb_add_test(projector_test unit)
neb_add_test(solver_test unit)
neb_add_test(io_test unit)
neb_add_test(symmetry_test unit)
neb_add_test(pipeline_test unit)
neb_add_test(multilevel_test unit)
neb_add_test(render_test unit)
neb_add_test(cli_test unit)
neb_add_test(backend_test unit gpu)
target_compile_definitions(cli_test PRIVATE NEB_EXE="$<TARGET_FILE:nebula3d>")
add_dependencies(cli_test nebula3d)
neb_add_test(viewer_test unit)
target_compile_definitions(viewer_test PRIVATE NEB_EXE="$<TARGET_FILE:nebula3d>")
add_dependencies(viewer_test nebula3d)

# MPI: the same binary under mpiexec for 1–4 ranks (oversubscribed on small
# machines; --allow-run-as-root because CI runs as root).
if(NEB_HAVE_MPI)
  add_executable(mpi_test mpi_test.cpp)
  target_link_libraries(mpi_test PRIVATE nebula3d_core GTest::gtest)
  foreach(p 1 2 3 4)
    add_test(NAME mpi_test_np${p}
             COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${p} --oversubscribe --allow-run-as-root
                     ${MPIEXEC_PREFLAGS} $<TARGET_FILE:mpi_test> ${MPIEXEC_POSTFLAGS})
    set_tests_properties(mpi_test_np${p} PROPERTIES LABELS mpi TIMEOUT 300 ENVIRONMENT "OMP_NUM_THREADS=1")
  endforeach()
  # A failing rank stops every rank with a message instead of a hang.
  add_test(NAME mpi_failing_rank_stops_all
           COMMAND ${CMAKE_COMMAND} -DMPIEXEC=${MPIEXEC_EXECUTABLE} -DEXE=$<TARGET_FILE:nebula3d>
                   -DWORK=${CMAKE_BINARY_DIR}/mpi_fail -P ${CMAKE_CURRENT_SOURCE_DIR}/mpi_failing_rank.cmake)
  set_tests_properties(mpi_failing_rank_stops_all PROPERTIES LABELS mpi TIMEOUT 120 ENVIRONMENT "OMP_NUM_THREADS=1")
endif()

# The Python module's tests (pytest), when the module is built and pytest is there.
if(NEB_HAVE_PYTHON)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE NEB_NO_PYTEST
                  OUTPUT_QUIET ERROR_QUIET)
  if(NEB_NO_PYTEST EQUAL 0)
    add_test(NAME python_test COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/python)
    set_tests_properties(python_test PROPERTIES LABELS unit TIMEOUT 300
                         ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;NEB_EXE=$<TARGET_FILE:nebula3d>")
  else()
    message(STATUS "nebula3d: python3-pytest or python3-numpy missing: the Python tests are not registered")
  endif()
endif()
