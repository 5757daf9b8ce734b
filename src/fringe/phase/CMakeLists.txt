fringe_add_module(NAME phase
  SOURCES phase_shift.cc noise_estimate.cc
  PUBLIC_DEPS fringe::core opencv_core
  PRIVATE_DEPS Eigen3::Eigen)
# errno from sqrt, and comparisons treated as possibly trapping, would keep branches in the
# per-pixel loops and stop their vectorisation. Neither changes any computed value.
target_compile_options(fringe_phase PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-trapping-math>)
fringe_add_test(phase phase_shift_test Eigen3::Eigen)
fringe_add_test(phase fast_atan2_test)
fringe_add_test(phase noise_estimate_test)
