# Google Benchmark kernels, one binary per module: bench/<module>_benchmark.cc.
foreach(module phase unwrap geometry sim pipeline)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}_benchmark.cc" AND TARGET fringe::${module})
    fringe_add_benchmark(${module}_benchmark ${module}_benchmark.cc fringe::${module} fringe::io)
  endif()
endforeach()
