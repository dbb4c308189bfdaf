# smoke (the default study): a small box, size ratios on either side of the free-sifting
# threshold, a static run and five shear rates per R (two at gd* >= 0.4, so that the
# high-shear laws have points), enough passes for error bars. About 20 minutes on 2 cores.
PREPARE_OPTS := --lx 10 --lz 6 --height 12 --seed 1
EQ_OPTS      := --spinup-strain 1 --window-strain 0.5 --verify-strain 3
RATIOS       := 3 8
GDSTARS      := 0.03 0.1 0.2 0.5 1
# A frame of 4 fines every 0.02 s (fig7_trajectories in the report; about 32 kB per run).
SHEAR_OPTS   := --passes 100 --max-time 5 --active-fines 8 --trajectory-every 0.02 --trajectory-fines 4
# R = 3 sits below the free-sifting threshold: most fines are held, so more of them at once
# (sub-cycled coupling there, tracer at R = 8: SUBCYCLED_FROM_R and TRACER_FROM_R, Makefile.study).
SHEAR_OPTS_R3 := --active-fines 24
THROATS_GDSTARS := 0.03 0.1
CHECKPOINT_EVERY := 0.5
