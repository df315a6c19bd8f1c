# Leg 4 of the non-IP study (2026-12-21, the engine of commit 35d35bc = main at e3fac0c: hip-rooted
# 500 us macro steps, implicit ground damping): from leg 3's best, results/study17/non_ip_leg3_best.json
# (R² -242.3 under this engine), with a smaller initial step than leg 3 (0.01: at 0.03 ten of the
# first eleven walks fell) and IPOP restarts on one thread (results are the same for any thread
# count). Stopped by hand at generation 445 (4906 walks, 71 min wall beside CI runs) with sigma at
# 0.0002 and no restart triggered; rerunning the same command with the same --out resumes from its checkpoint.
mkdir -p runs/study17 && nohup nice -n 10 target/release/vpp optimize --task min_r2 --params results/study17/non_ip_leg3_best.json --sigma0 0.01 --restarts 4 --generations 2000 --seed 41 --threads 1 --no-figures --out runs/study17/nonip4c > runs/study17/nonip4c.log 2>&1 &
# The engine is a setting of the checkpoint: a binary with another default engine (e.g. the 1 ms default since commit 06aa9a5) refuses to resume it, naming "sim"; use the binary of the commit named above.
