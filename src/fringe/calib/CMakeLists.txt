fringe_add_module(NAME calib
  SOURCES board.cc board_capture.cc calibrate.cc phase_shifter.cc report.cc
  PUBLIC_DEPS fringe::core fringe::pattern fringe::geometry fringe::phase fringe::unwrap fringe::decode
              fringe::io Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_calib3d opencv_imgproc opencv_imgcodecs)
fringe_add_test(calib board_test fringe::sim)
fringe_add_test(calib phase_shifter_test)
fringe_add_test(calib calibrate_test fringe::sim)
