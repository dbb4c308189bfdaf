# fig1: the published grid (Fig. 1): R from 2 to 10, gd* from 0.003 to 1.5 (13 values, 4 of
# them >= 0.4), a static run per R, the default box (20 x 10 x 20 d).
# Runs stop at a precision (percola-shear --target-stderr, docs/model.md "Runs that stop at a
# precision"): 5 % below the free-sifting threshold at gd* <= 0.1, where passes are slow and
# the low-shear fit needs no more, 2.5 % elsewhere; --max-time caps the runs whose fines
# barely move (R = 2 at gd* = 0.003: vp* ~ 0.001, a pass in ~100 s).
# 64 fines at once: they never meet, and in the tracer (R >= 6.5) they do not act on the bed,
# so their number changes only how fast passes accumulate (measured below the threshold:
# results/bench/subcycled.md, "Active fines": 16 and 64 agree, chi2 = 7.1 over 5). The tracer
# runs of R = 7 and 8 at gd* >= 0.4 take 256 at once: at R = 10 and gd* = 1, 256 fines agreed
# with 64 (chi2 = 4.6 over 3) and reached the 2.5 % target on 2.25 times less CPU
# (results/bench/subcycled.md, "Tracer fines at once"). Below gd* = 0.4 a tracer run ends at
# the drift's block floor whatever its fines, so 64 cost less there; R = 6.5 and 10 keep the
# 64 their high-shear runs were made with.
# `make -f Makefile.study plan STUDY=fig1` prints the predicted cost; the README gives it.
# Throats on the beds at several gd* show that P_p hardly depends on the shear rate.
PREPARE_OPTS := --seed 1
EQ_OPTS      := --verify-strain 3
RATIOS       := 2 3 4 5 6 6.5 7 8 10
GDSTARS      := 0.003 0.005 0.01 0.02 0.03 0.05 0.1 0.14 0.2 0.4 0.6 1 1.5
SHEAR_OPTS   := --passes 0 --max-time 120 --active-fines 64 --target-stderr 0.025
BELOW_RT     := 2 3 4 5 6
SLOW_GDSTARS := 0.003 0.005 0.01 0.02 0.03 0.05 0.1
$(foreach R,$(BELOW_RT),$(foreach g,$(SLOW_GDSTARS),$(eval SHEAR_OPTS_R$(R)_GD$(g) := --target-stderr 0.05)))
$(foreach R,7 8,$(foreach g,0.4 0.6 1 1.5,$(eval SHEAR_OPTS_R$(R)_GD$(g) := --active-fines 256)))
# A static bed below the threshold holds its fines: 20 s shows that they stay. R = 6.5 sits
# at the threshold these beds have (R at P_p = 0.99: 6.54 +- 0.02): its static bed held 62 of
# 64 fines after 38 s, so it gets the same 20 s.
$(foreach R,$(BELOW_RT) 6.5,$(eval SHEAR_OPTS_R$(R)_GDstatic := --max-time 20))
# A static bed's closed pores never release a fine: one that goes no lower for 2 s (eight
# times the longest released trap in these beds) is held, its pass ended and left out of v_p, and
# another inserted (docs/model.md, "Held fines"). Without it the R = 7 and 10 statics did not
# reach 2.5 % in 110 and 51 s: the stuck fines' band time held v_p's error at 4-13 %.
SHEAR_OPTS_GDstatic := --hold-after 2
THROATS_GDSTARS := 0.003 0.03 0.1 0.4
CHECKPOINT_EVERY := 1
