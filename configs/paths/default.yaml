# Where data, caches and runs live (relative to the working directory unless absolute).
data_dir: ${oc.env:ARGUS_DATA_DIR,data}
cache_dir: ${oc.env:ARGUS_CACHE_DIR,${paths.data_dir}/cache}
log_dir: ${oc.env:ARGUS_LOG_DIR,outputs}
results_dir: ${oc.env:ARGUS_RESULTS_DIR,results}   # committed evaluation results (the study's cells)
