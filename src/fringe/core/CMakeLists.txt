fringe_add_module(NAME core
  SOURCES progress.cc
  PUBLIC_DEPS TBB::tbb)
fringe_add_test(core error_test)
