# Leg 5 of the non-IP study (2026-12-21, the 1 ms default engine, binary of commit 74c2b62
# with --tol-x): from leg 3's best (R² -258.6 under this engine, -251.7 under RK4), sigma0 0.01,
# tol_x 0.001 so that IPOP restarts can fire, one thread beside the archive study. Stopped by hand
# at generation 259 (2860 walks, 1226 s wall): best R² -327.4, steady under the default engine, but under
# RK4 10 us it falls (pelvis low) before the analysis window. The engine is a setting of the
# checkpoint: resume with a binary of the same default engine.
mkdir -p runs/study17 && nohup nice -n 10 target/release/vpp optimize --task min_r2 --params results/study17/non_ip_leg3_best.json --sigma0 0.01 --tol-x 0.001 --restarts 6 --generations 2000 --seed 61 --threads 1 --no-figures --out runs/study17/nonip5 > runs/study17/nonip5.log 2>&1 &
