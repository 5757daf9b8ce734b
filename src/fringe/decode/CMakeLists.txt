fringe_add_module(NAME decode
  SOURCES scan_plan.cc decode_pass.cc decoder.cc
  PUBLIC_DEPS fringe::core fringe::pattern fringe::phase fringe::unwrap opencv_core
  PRIVATE_DEPS opencv_imgproc TBB::tbb)
fringe_add_test(decode scan_plan_test)
fringe_add_test(decode decoder_test fringe::sim)
