fringe_add_e2e_test(phase phase_scan_test fringe::phase fringe::pipeline fringe::sim fringe::eval)
