# Leg 6 of the non-IP study (2026-12-23, binary of commit 7f280d7; later commits up to the one
# that committed this file walk bit-identically): from leg 3's best (R² -289.2 under this
# scheme, -251.7 under RK4 10 us), the optimisation itself under the fine scheme (semi-implicit
# Euler 20 us, within 0.1 % of the reference on the gait measures; about 3 s per walk), so that
# every score is the reference's to that accuracy. sigma0 0.01, tol_x 0.001, IPOP restarts, two
# threads (results are the same for any thread count). Stopped by hand at generation 49 (550
# walks, 3549 s wall beside other work). Rerunning the same command with the same --out resumes.
mkdir -p runs/study17 && nohup nice -n 19 target/release/vpp optimize --task min_r2 --params results/study17/non_ip_leg3_best.json --scheme semi-implicit-euler --sigma0 0.01 --tol-x 0.001 --restarts 6 --generations 2000 --seed 71 --threads 2 --no-figures --out runs/study17/nonip6 > runs/study17/nonip6.log 2>&1 &
