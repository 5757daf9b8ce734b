# the fringe binary (added with the pipeline)
