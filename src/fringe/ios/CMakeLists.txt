# The intraoral-scanner layer: real-time stitching of patches (ICP against the growing model,
# TSDF fusion, re-localisation, loop closure) and the evaluation of full-arch scans against a
# labelled reference the way dental studies measure scanners (trueness, precision, cross-arch
# distances, deviation maps). Above register/ and merge/; links no simulator.
fringe_add_module(NAME ios
  SOURCES stitch.cc evaluate.cc
  PUBLIC_DEPS fringe::merge fringe::register fringe::mesh fringe::geometry fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS Open3D::Open3D TBB::tbb opencv_imgproc)
fringe_add_test(ios stitch_test)
fringe_add_test(ios evaluate_test opencv_imgcodecs)
if(FRINGE_BUILD_BENCHMARKS)
  fringe_add_benchmark(ios_evaluate_benchmark ${CMAKE_CURRENT_SOURCE_DIR}/evaluate_benchmark.cc fringe::ios)
endif()
