# What the CLI, the studio and the bindings run: simulate, reconstruct (files in, files out),
# evaluate, calibrate, reference-plane calibration, demo. Above the engine.
fringe_add_module(NAME jobs
  SOURCES jobs.cc reference_plane_job.cc mesh_job.cc register_job.cc multiview_job.cc
          acceptance_job.cc ios_job.cc
  PUBLIC_DEPS fringe::pipeline fringe::decode fringe::io fringe::geometry fringe::pattern fringe::mesh fringe::register fringe::merge
              fringe::acceptance fringe::ios
              nlohmann_json::nlohmann_json
  PRIVATE_DEPS fringe::sim fringe::calib fringe::eval fringe::merge opencv_imgcodecs opencv_imgproc)
