# Per-point labels stored with the sweeps (.label files, a bag's `label` field).
kind: file
id_map: null          # what the stored ids are: null = RELLIS-3D ids; semantickitti = SemanticKITTI ids
                      # (ross.taxonomy.SEMANTICKITTI_TO_RELLIS); or a table {id: RELLIS-3D id or name}, inline or a YAML file
unknown_ids: error    # ids outside that set: error (names them), or drop (to void; the count is printed and reported)
