file(GLOB NEB_CORE_SOURCES CONFIGURE_DEPENDS
  nebula3d/core/*.cpp nebula3d/geometry/*.cpp nebula3d/projectors/*.cpp nebula3d/solvers/*.cpp
  nebula3d/symmetry/*.cpp nebula3d/io/*.cpp nebula3d/render/*.cpp nebula3d/phantoms/*.cpp
  nebula3d/distributed/*.cpp nebula3d/photo/*.cpp nebula3d/schedule/*.cpp nebula3d/viewer/*.cpp)

# The viewer's page (one HTML file with its JavaScript inline) goes into the
# library as a string; editing the page re-runs this step.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/nebula3d/viewer/viewer.html NEB_VIEWER_HTML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nebula3d/viewer/viewer.html)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/nebula3d/viewer/viewer_page.cpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/viewer_page.cpp @ONLY)

add_library(nebula3d_core STATIC ${NEB_CORE_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/viewer_page.cpp)
target_include_directories(nebula3d_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(nebula3d_core
  PUBLIC neb_flags OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json fmt::fmt
  PRIVATE PNG::PNG JPEG::JPEG TIFF::TIFF PkgConfig::CFITSIO PkgConfig::TOMLPP z neb_opencv)
if(NEB_HAVE_OPENVDB)
  target_compile_definitions(nebula3d_core PRIVATE NEB_HAVE_OPENVDB)
  target_include_directories(nebula3d_core PRIVATE ${OPENVDB_INCLUDE_DIR})
  target_link_libraries(nebula3d_core PRIVATE ${OPENVDB_LIBRARY} TBB::tbb)
endif()
if(NEB_HAVE_OPENEXR)
  target_compile_definitions(nebula3d_core PRIVATE NEB_HAVE_OPENEXR)
  target_link_libraries(nebula3d_core PRIVATE OpenEXR::OpenEXR)
endif()
if(NEB_HAVE_HTTPLIB)
  target_compile_definitions(nebula3d_core PRIVATE NEB_HAVE_HTTPLIB)
  target_link_libraries(nebula3d_core PRIVATE PkgConfig::HTTPLIB)
endif()
target_link_libraries(nebula3d_core PUBLIC Threads::Threads)
if(NEB_HAVE_MPI)
  target_compile_definitions(nebula3d_core PUBLIC NEB_HAVE_MPI)
  target_link_libraries(nebula3d_core PUBLIC MPI::MPI_CXX)
endif()
if(NEB_HAVE_CUDA)
  # The device code is a library of its own (nvcc gets none of the C++
  # flags); it uses only header code of the core, so it links after it.
  add_library(nebula3d_gpu STATIC nebula3d/gpu/projector_cuda.cu)
  target_include_directories(nebula3d_gpu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  find_package(CUDAToolkit REQUIRED)
  # The static runtime: the program then starts (and `auto` takes the CPU)
  # on machines without the CUDA libraries or a driver.
  if(TARGET CUDA::cudart_static)
    target_link_libraries(nebula3d_gpu PUBLIC CUDA::cudart_static)
  else()
    target_link_libraries(nebula3d_gpu PUBLIC CUDA::cudart)
  endif()
  target_compile_definitions(nebula3d_core PUBLIC NEB_HAVE_CUDA)
  target_link_libraries(nebula3d_core PUBLIC nebula3d_gpu)
else()
  target_sources(nebula3d_core PRIVATE nebula3d/gpu/no_cuda.cpp)
endif()

# The commands are a library too (the program and the Python module share
# its option tables); main.cpp is the program alone.
file(GLOB NEB_CMD_SOURCES CONFIGURE_DEPENDS nebula3d/cmd/*.cpp)
list(REMOVE_ITEM NEB_CMD_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/nebula3d/cmd/main.cpp)
add_library(nebula3d_cli STATIC ${NEB_CMD_SOURCES})
target_link_libraries(nebula3d_cli PUBLIC nebula3d_core CLI11::CLI11 PRIVATE PkgConfig::TOMLPP)
add_executable(nebula3d nebula3d/cmd/main.cpp)
target_link_libraries(nebula3d PRIVATE nebula3d_cli)
# What `nebula3d info` reports about the build.
set(NEB_NATIVE_TEXT "no")
if(NEB_NATIVE AND NEB_HAS_MARCH_NATIVE)
  set(NEB_NATIVE_TEXT "yes (-march=native)")
endif()
target_compile_definitions(nebula3d_cli PUBLIC NEB_VERSION="${PROJECT_VERSION}" NEB_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
                           NEB_NATIVE_BUILD="${NEB_NATIVE_TEXT}" NEB_CUDA_ARCHS="${CMAKE_CUDA_ARCHITECTURES}")

if(NEB_HAVE_PYTHON)
  # NO_EXTRAS: no LTO (it only slows the link and warns inside pybind11).
  pybind11_add_module(nebula3d_python MODULE NO_EXTRAS nebula3d/python/module.cpp)
  target_link_libraries(nebula3d_python PRIVATE nebula3d_cli)
  set_target_properties(nebula3d_python PROPERTIES OUTPUT_NAME nebula3d
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
  # Debian's site directory for packages installed outside the system's own.
  install(TARGETS nebula3d_python LIBRARY DESTINATION lib/python3/dist-packages)
endif()
install(TARGETS nebula3d RUNTIME DESTINATION bin)
