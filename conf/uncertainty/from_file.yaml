# Cases from a file: `uncertainty=from_file uncertainty.path=cases.parquet` (or .csv), one row per
# case, columns from Ix ... t_f, phi_*0 and an optional case_id; missing columns take the nominal.
name: from_file
description: cases read from a file
path: ???
