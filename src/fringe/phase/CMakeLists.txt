fringe_add_module(NAME phase
  SOURCES phase_shift.cc
  PUBLIC_DEPS fringe::core opencv_core
  PRIVATE_DEPS Eigen3::Eigen)
fringe_add_test(phase phase_shift_test)
fringe_add_test(phase fast_atan2_test)
