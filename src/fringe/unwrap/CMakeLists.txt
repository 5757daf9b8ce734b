fringe_add_module(NAME unwrap
  SOURCES temporal.cc gray_code.cc order_consistency.cc order_outliers.cc order_growth.cc
  PUBLIC_DEPS fringe::core opencv_core)
fringe_add_test(unwrap temporal_test)
fringe_add_test(unwrap gray_code_test)
fringe_add_test(unwrap order_consistency_test)
fringe_add_test(unwrap order_outliers_test)
fringe_add_test(unwrap order_growth_test)
