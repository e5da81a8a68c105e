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
neb_add_test(render_test unit)
neb_add_test(cli_test unit)
target_compile_definitions(cli_test PRIVATE NEB_EXE="$<TARGET_FILE:nebula3d>")
add_dependencies(cli_test nebula3d)
