# Leg 7 of the non-IP study (2026-12-23, binary of commit e185f63, the 1 ms default engine; its
# walks are bit-identical to those of 7f280d7): from leg 3's best, sigma0 0.01, tol_x 0.001 so
# that IPOP restarts fire, seed 81; one thread for 77 generations, then resumed with two (the
# results do not depend on the thread count). Stopped by hand at generation 568 (11,231 walks,
# 4089 s wall beside other work), best R² -1008.4 under the default engine (the staged cost clips
# the task term at -1000, docs/metrics.md §5.2). Rerunning the same command with the same --out
# resumes from its checkpoint (results/study17/runs/nonip7 holds the checkpoint, best.json and the
# gzipped archive: gunzip the archive into runs/study17/nonip7/archive.jsonl and copy the other
# two beside it).
mkdir -p runs/study17 && nohup nice -n 10 target/release/vpp optimize --task min_r2 --params results/study17/non_ip_leg3_best.json --sigma0 0.01 --tol-x 0.001 --restarts 6 --generations 3000 --seed 81 --threads 2 --no-figures --out runs/study17/nonip7 >> runs/study17/nonip7.log 2>&1 &
# The screen under the fine scheme (the 40 steady archived gaits with the most negative R²) and
# the RK4 check of its 8 most negative survivors:
python3 scripts/screen_archive.py runs/study17/nonip7 --below -273.43 --top 40 --jobs 2 --out results/study17/non_ip_leg7_screen_top.csv
# for each model file M of those 8: target/release/vpp evaluate --params M --seconds 20 --json --scheme rk4
# (results/study17/non_ip_leg7_rk4.csv); the most negative, g566_e11166, is non_ip_leg7_best.json.
