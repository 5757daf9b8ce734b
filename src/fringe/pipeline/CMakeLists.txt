# The reconstruction engine: links no simulator, calibration, evaluation, GUI or Python.
fringe_add_module(NAME pipeline
  SOURCES reconstruct.cc
  PUBLIC_DEPS fringe::core fringe::pattern fringe::phase fringe::unwrap fringe::decode
              fringe::geometry fringe::io opencv_core
  PRIVATE_DEPS TBB::tbb)
fringe_add_test(pipeline reconstruct_test fringe::sim fringe::eval)
