fringe_add_module(NAME eval
  SOURCES fit.cc evaluate.cc
  PUBLIC_DEPS fringe::core fringe::io fringe::geometry Eigen3::Eigen opencv_core
              nlohmann_json::nlohmann_json)
fringe_add_test(eval fit_test)
fringe_add_test(eval evaluate_test)
