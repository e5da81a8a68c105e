if(benchmark_FOUND)
foreach(b projector_bench channel_walk_bench solver_bench render_bench validate_ml validate_symmetric validate_asymmetric validate_abel_colour)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${b}.cpp)
    add_executable(${b} ${b}.cpp)
    target_link_libraries(${b} PRIVATE nebula3d_core benchmark::benchmark)
  endif()
endforeach()
endif()

# The whole default command on a photograph (issue #12): it runs the program.
add_executable(photo_bench photo_bench.cpp)
target_link_libraries(photo_bench PRIVATE nebula3d_core)
target_compile_definitions(photo_bench PRIVATE NEB_EXE="$<TARGET_FILE:nebula3d>" NEB_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(photo_bench nebula3d)

# How visible the fills of removed stars are (issue #23 item 3).
add_executable(fill_check fill_check.cpp)
target_link_libraries(fill_check PRIVATE nebula3d_core neb_opencv)

# Backend throughput (issue #14, bench/gpu_check.sh): a plain program, no Google Benchmark.
add_executable(backend_bench backend_bench.cpp)
target_link_libraries(backend_bench PRIVATE nebula3d_core)
