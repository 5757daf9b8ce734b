fringe_add_e2e_test(calib board_to_scan_test fringe::calib fringe::sim fringe::pipeline fringe::eval)
fringe_add_e2e_test(calib calibration_accuracy_test fringe::calib fringe::sim)
fringe_add_e2e_test(calib reference_plane_job_test fringe::jobs fringe::sim)
