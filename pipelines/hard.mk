# hard: the catalogue of hard cases (README, "Hard cases"), report in results/hard/report.md.
# Not a percolation study: each row is a scene where DEM codes break (tiny fines, high
# pressure, fast shear, extreme material values, boundaries, long runs), which must run to
# completion with the invariants holding, or (row 6) stop through them with a clear message.
# Rows 1, 2, 3 and the sheared half of 5 run the stage executables on a small bed; rows 4-8
# run through build/bin/percola-hardcases (tools/). Makefile.study's `hard` block holds the
# rules; this file only sets the parameters. About 6 minutes on 1 core.
CUSTOM_STUDY := hard
# No beds, ratios or shear rates for the generic chain (it has nothing to do here).
BEDS     :=
RATIOS   :=
GDSTARS  :=
STATIC   := no

# The small bed (530 bed particles between the rough walls, h about 12 d) and its
# equilibration at the top of the study's range of shear rates.
HARD_PREPARE_OPTS := --lx 8 --lz 6 --height 10 --seed 1
HARD_GDSTAR       := 1.5
HARD_EQ_OPTS      :=
# Slow shear for the sheared saddle case (row 5).
HARD_SLOW_GDSTAR  := 0.1
HARD_SLOW_EQ_OPTS := --spinup-strain 0.5 --window-strain 0.25 --verify-strain 1 --max-windows 30

# Two-way fines of d/3 in the bed's force chains at these pressures need their own overlap
# bound: a fine-bed contact carrying the same force as a bed-bed one overlaps, relative to
# the fine's radius, R ((R+1)/2)^(1/3) = 3.8 times as much (Hertz, R* = r/(R+1) instead of
# r/2), so the default bound (10 times the bed-bed static overlap, 0.28 at 30 kPa) is
# reached by fines wedged in strong chains; rows 2 and 3 bound every contact at half the
# smaller radius instead (the report gives the reason and the overlaps measured).
HARD_TWO_WAY_BOUND := --overlap-bound 0.5
# Row 1: fines of d/50, tracer mode (sub-cycled), at gd* = HARD_GDSTAR.
ROW1_OPTS := --R 50 --coupling tracer --passes 0 --max-time 3 --active-fines 8 --seed 1
# Row 2: a long run (2.5 s, 166 strain units, two-way fines) at the P0 the equilibrate stage settled on and
# at the highest P0 its search reached.
ROW2_OPTS := --R 3 --coupling two-way --passes 0 --max-time 2.5 --active-fines 4 --seed 1 $(HARD_TWO_WAY_BOUND)
# Row 3: extreme restitution and friction. The shear stage overrides only the bed-fine
# pair (--restitution-bed-fine, --friction-bed-fine); every pair at once is set in the
# prepare stage (--restitution, --friction), so row 3 runs both: settled beds (undriven,
# energy watched) and sheared runs with two-way fines.
ROW3_VALUES_E  := 0.05 1.0
ROW3_VALUES_MU := 0 1
# With e = 1 (no normal damping) the bed's elastic vibrations decay only through friction
# slip: after 10 s its kinetic energy is still 1.4e-5 m g d per particle, above the default
# settled criterion (1e-6), so that bed is called settled at 1e-4.
ROW3_BED_OPTS_e1.0 := --settle-ke 1e-4
ROW3_SHEAR_OPTS := --R 3 --coupling two-way --passes 0 --max-time 0.5 --active-fines 4 --seed 1 $(HARD_TWO_WAY_BOUND)
# Row 5 (sheared half): R = 20 fines in the slowly sheared bed, both integrators.
ROW5_SHEAR_OPTS := --R 20 --coupling tracer --passes 0 --max-time 3 --active-fines 8 --seed 1
# Row 6: dt fractions run on the equilibrated gd* = 1.5 bed; from ROW6_UNSTABLE on the run
# must stop through the invariants, and with the bound lifted it must still blow up.
ROW6_OPTS := --fractions 0.2,0.4,0.5,0.55,0.6,0.8 --unstable 0.6 --max-time 0.3
# Row 7: steps of the boundary scene. Row 8: steps of the static bed and its bounds.
ROW7_OPTS := --steps 200000
ROW8_OPTS := --steps 1000000 --drift-bound 1e-3 --max-drift-bound 0.05 --energy-tolerance 1e-4
