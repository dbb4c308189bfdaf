# ci: the whole chain on a tiny bed, in under 3 minutes on 2 cores. The test command runs
# it after the unit tests, so that the pipeline itself is tested in CI.
PREPARE_OPTS := --lx 6 --lz 5 --height 8 --seed 1
EQ_OPTS      := --spinup-strain 0.5 --window-strain 0.25 --verify-strain 1 --max-windows 30
RATIOS       := 3 8
GDSTARS      := 0.05 0.1 0.2 0.5 1
# The pipeline, not the physics, is under test here: tracer coupling at every R (fast).
TRACER_FROM_R := 0
# A trajectory of 4 fines per run (fig7_trajectories in the report). Every run ends at its
# time, so that the test command can check the cost model's step counts against the runs'
# (tests/scripts/check_plan_counts.py: counts, not vp*).
SHEAR_OPTS   := --passes 0 --max-time 2.5 --active-fines 8 --trajectory-every 0.02 --trajectory-fines 4
THROATS_GDSTARS := 0.1
CHECKPOINT_EVERY := 0.2
