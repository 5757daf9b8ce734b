# Google Benchmark kernels, one binary per module: bench/<module>_benchmark.cc.
foreach(module phase unwrap geometry sim pipeline)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}_benchmark.cc" AND TARGET fringe::${module})
    # The benchmarks render their inputs on the virtual scanner.
    fringe_add_benchmark(${module}_benchmark ${module}_benchmark.cc fringe::${module} fringe::io
                         fringe::sim)
  endif()
endforeach()
# Our side of bench/unwrap_peers.py (spatial unwrapping against scikit-image and OpenCV).
add_executable(unwrap_tool unwrap_tool.cc)
target_link_libraries(unwrap_tool PRIVATE fringe::unwrap fringe::phase fringe::sim)
# Mesh kernels on a virtual scan, and our side of bench/mesh_peers.py (against Open3D's Python).
if(TARGET fringe::mesh)
  fringe_add_benchmark(mesh_benchmark mesh_benchmark.cc fringe::mesh fringe::pipeline fringe::sim
                       fringe::pattern)
  add_executable(mesh_tool mesh_tool.cc)
  target_link_libraries(mesh_tool PRIVATE fringe::mesh fringe::io nlohmann_json::nlohmann_json)
endif()
# The intraoral probe's per-patch budget: reconstruct, register, fuse (ios/stitch.h).
if(TARGET fringe::ios)
  fringe_add_benchmark(ios_benchmark ios_benchmark.cc fringe::ios fringe::pipeline fringe::sim
                       fringe::pattern)
endif()
