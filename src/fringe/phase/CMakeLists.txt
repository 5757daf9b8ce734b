fringe_add_module(NAME phase
  SOURCES phase_shift.cc noise_estimate.cc phase_method.cc unknown_shifts.cc fourier.cc gamma.cc
          methods/least_squares.cc methods/closed_form.cc methods/carre.cc methods/aia.cc
          methods/ratio3.cc methods/two_plus_one.cc methods/ftp.cc
          quality_map.cc
  PUBLIC_DEPS fringe::core fringe::geometry opencv_core
  PRIVATE_DEPS Eigen3::Eigen opencv_imgproc)
# errno from sqrt, and comparisons treated as possibly trapping, would keep branches in the
# per-pixel loops and stop their vectorisation. Neither changes any computed value.
target_compile_options(fringe_phase PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-trapping-math>)
fringe_add_test(phase phase_shift_test Eigen3::Eigen)
fringe_add_test(phase fast_atan2_test)
fringe_add_test(phase noise_estimate_test)
fringe_add_test(phase phase_method_test)
fringe_add_test(phase unknown_shifts_test)
fringe_add_test(phase fourier_test)
fringe_add_test(phase gamma_test)
fringe_add_test(phase quality_map_test fringe::unwrap)
