# Merging of registered views into one surface: TSDF fusion with per-pixel noise weights
# (marching cubes by Open3D) and screened Poisson over the views' oriented points.
# Above mesh/ and geometry/; the engine never links it.
fringe_add_module(NAME merge
  SOURCES view.cc tsdf.cc points.cc
  PUBLIC_DEPS fringe::mesh fringe::geometry fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS Open3D::Open3D TBB::tbb)
fringe_add_test(merge tsdf_test)
fringe_add_test(merge points_test)
if(FRINGE_BUILD_BENCHMARKS)
  # Kernels and our side of bench/merge_peers.py (against Open3D's Python TSDF). Declared here,
  # beside the module, so that bench/CMakeLists.txt needs no entry for them.
  fringe_add_benchmark(merge_benchmark ${PROJECT_SOURCE_DIR}/bench/merge_benchmark.cc fringe::merge)
  add_executable(merge_tool ${PROJECT_SOURCE_DIR}/bench/merge_tool.cc)
  target_link_libraries(merge_tool PRIVATE fringe::merge opencv_imgcodecs nlohmann_json::nlohmann_json TBB::tbb)
endif()
