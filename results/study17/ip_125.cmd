# The IP run at the paper's speed (2026-12-21, the engine of commit c9fb6ca: hip-rooted 500 us macro
# steps, implicit ground damping): paper eq. 2 with v_tgt = 1.25 m/s, from results/ip_gait.json
# (R² 0.962 at 1.213 m/s), sigma0 0.01, IPOP restarts, one thread (results do not depend on the
# thread count). Stopped by hand at generation 177 (1958 walks, 1713 s wall) with sigma at 0.0007
# and no restart triggered; the same command with the same --out resumes from its checkpoint.
mkdir -p runs/study17 && nohup nice -n 10 target/release/vpp optimize --task max_r2 --target-speed 1.25 --params results/ip_gait.json --sigma0 0.01 --restarts 3 --generations 600 --seed 51 --threads 1 --no-figures --out runs/study17/ip5 > runs/study17/ip5.log 2>&1 &
# The engine is a setting of the checkpoint: a binary with another default engine (e.g. the 1 ms default since commit 06aa9a5) refuses to resume it, naming "sim"; use the binary of the commit named above.
