fringe_add_module(NAME pipeline
  SOURCES scan_plan.cc decode_pass.cc reconstruct.cc jobs.cc reference_plane_job.cc
  PUBLIC_DEPS fringe::phase fringe::unwrap fringe::geometry fringe::io fringe::sim fringe::calib
              fringe::eval
              nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_imgcodecs)
fringe_add_test(pipeline scan_plan_test)
fringe_add_test(pipeline reconstruct_test)
