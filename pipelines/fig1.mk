# fig1: the published grid (Fig. 1): R from 2 to 10, gd* from 0.003 to 1.5 (13 values, 4 of
# them >= 0.4), a static run per R, the default box; thousands of passes for R >= 7.
# Throats on the beds at several gd* show that P_p hardly depends on the shear rate.
# Hours to days on a workstation: run it with make -j (or on a cluster, see README).
PREPARE_OPTS := --seed 1
EQ_OPTS      := --verify-strain 3
RATIOS       := 2 3 4 5 6 6.5 7 8 10
GDSTARS      := 0.003 0.005 0.01 0.02 0.03 0.05 0.1 0.14 0.2 0.4 0.6 1 1.5
SHEAR_OPTS   := --passes 500 --max-time 200 --active-fines 16
SHEAR_OPTS_R7  := --passes 2000
SHEAR_OPTS_R8  := --passes 2000
SHEAR_OPTS_R10 := --passes 3000
THROATS_GDSTARS := 0.003 0.03 0.1 0.4
CHECKPOINT_EVERY := 1
