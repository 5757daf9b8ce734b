fringe_add_e2e_test(mesh mesh_scan_test fringe::mesh fringe::sim fringe::pipeline fringe::eval
                    fringe::pattern)
