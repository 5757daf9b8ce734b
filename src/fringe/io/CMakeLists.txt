fringe_add_module(NAME io
  SOURCES file_util.cc json_util.cc pattern_json.cc calibration_io.cc scan.cc float_tiff.cc
          ply.cc ground_truth.cc preview.cc
  PUBLIC_DEPS fringe::core fringe::pattern fringe::geometry nlohmann_json::nlohmann_json
              Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgcodecs opencv_imgproc spdlog::spdlog)
fringe_add_test(io pattern_json_test)
fringe_add_test(io calibration_io_test)
fringe_add_test(io scan_test opencv_imgcodecs)
fringe_add_test(io ply_test opencv_imgcodecs)
fringe_add_test(io ground_truth_test opencv_imgcodecs)
fringe_add_test(io preview_test)
