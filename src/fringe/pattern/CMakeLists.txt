fringe_add_module(NAME pattern
  SOURCES pattern.cc pattern_set.cc
  PUBLIC_DEPS fringe::core opencv_core
  PRIVATE_DEPS opencv_imgproc)
fringe_add_test(pattern pattern_test)
fringe_add_test(pattern pattern_set_test)
