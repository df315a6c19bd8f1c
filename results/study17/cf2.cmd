# The paper's third run under the 1 ms default engine (2026-12-21, binary of commit 06aa9a5): eq. 1
# plus 10 x CF (|F|.|v| weighting), from the GH2010 defaults, IPOP restarts on one thread. Stopped by
# hand at generation 270 (2981 walks, 1584 s wall beside other work) with sigma at 0.0011 and no
# restart triggered. The engine is a setting of the checkpoint: resume with that commit's binary.
mkdir -p runs/study17 && nohup nice -n 10 target/release/vpp optimize --task min_r2_cf --cf-weight 10 --cf-weighting force_times_speed --sigma0 0.02 --restarts 4 --generations 400 --seed 31 --threads 1 --no-figures --out runs/study17/cf2 > runs/study17/cf2.log 2>&1 &
