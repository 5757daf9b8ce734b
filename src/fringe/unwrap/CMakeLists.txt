fringe_add_module(NAME unwrap
  SOURCES temporal.cc gray_code.cc order_consistency.cc order_outliers.cc order_growth.cc
          marker.cc
          # Spatial unwrapping: the method table, the shared parts, one file per method.
          spatial/spatial.cc spatial/common.cc
          spatial/scanline.cc spatial/flood_fill.cc spatial/quality_guided.cc
          spatial/multilevel.cc spatial/reliability.cc spatial/goldstein.cc
          spatial/least_squares.cc spatial/tiled.cc
  PUBLIC_DEPS fringe::core opencv_core
  PRIVATE_DEPS opencv_imgproc)
# As in the phase module: errno and trapping comparisons would keep branches in the per-pixel
# loops (residues, reliability) and stop their vectorisation; no computed value changes.
target_compile_options(fringe_unwrap PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-trapping-math>)
fringe_add_test(unwrap temporal_test)
fringe_add_test(unwrap gray_code_test)
fringe_add_test(unwrap order_consistency_test)
fringe_add_test(unwrap order_outliers_test)
fringe_add_test(unwrap order_growth_test)
fringe_add_test(unwrap spatial_test)
fringe_add_test(unwrap marker_test)
