# paper: every published figure on the default scene (20 x 10 x 20 d); README, "The study",
# gives its plan (`make -f Makefile.study plan STUDY=paper`). It need not fit in a day.
# - Fig. 1 and 2: the fig1 grid (R = 2 to 10 at 13 shear rates, a static bed per R), with
#   fig1's precision targets and 64 fines at a time.
include pipelines/fig1.mk
# - The magenta points, R <= 6 at gamma_dot = 1 1/s: d = 2.5, 10 and 15 mm at g = 9.81, and
#   g = 4.91, 19.62 and 29.43 m/s^2 at d = 5 mm (gd* = sqrt(d / g) at 1 1/s).
# - The R = 7 shear-rate points at d = 5 mm: gamma_dot = 1, 3, 10, 30 and 100 1/s (gd* up to
#   2.26). The Letter's d = 10-15 mm at 100 1/s would mean gd* of 3-4 and P0 near 1 MPa,
#   outside anything validated here: left out.
# - Stiffness: the high-shear points of R = 3 and 8 on beds of Y = 5e6 and 5e8 Pa (the
#   default is 5e7).
BEDS := base d2.5 d10 d15 g4.91 g19.62 g29.43 r7 y5e6 y5e8
D_d2.5 := 0.0025
D_d10  := 0.01
D_d15  := 0.015
G_g4.91  := 4.91
G_g19.62 := 19.62
G_g29.43 := 29.43
GDSTARS_d2.5   := 0.01596
GDSTARS_d10    := 0.03193
GDSTARS_d15    := 0.03910
GDSTARS_g4.91  := 0.03191
GDSTARS_g19.62 := 0.01596
GDSTARS_g29.43 := 0.01303
MAGENTA := d2.5 d10 d15 g4.91 g19.62 g29.43
$(foreach b,$(MAGENTA),$(eval RATIOS_$(b) := 2 3 4 5 6)$(eval STATIC_$(b) := no)$(eval THROATS_GDSTARS_$(b) := none))
GDSTARS_r7 := 0.02258 0.06773 0.2258 0.6773 2.258
# Its two fastest points take fig1's 256 tracer fines of R = 7 at gd* >= 0.4.
SHEAR_OPTS_R7_GD0.6773 := --active-fines 256
SHEAR_OPTS_R7_GD2.258  := --active-fines 256
RATIOS_r7  := 7
STATIC_r7  := no
THROATS_GDSTARS_r7 := none
PREPARE_OPTS_y5e6 := --youngs-modulus 5e6
PREPARE_OPTS_y5e8 := --youngs-modulus 5e8
$(foreach b,y5e6 y5e8,$(eval GDSTARS_$(b) := 0.4 1 1.5)$(eval RATIOS_$(b) := 3 8)$(eval STATIC_$(b) := no)$(eval THROATS_GDSTARS_$(b) := none))
# The magenta rates are below the threshold's slow regime: 5 % there too.
$(foreach R,$(BELOW_RT),$(foreach g,$(GDSTARS_d2.5) $(GDSTARS_d10) $(GDSTARS_d15) $(GDSTARS_g4.91) $(GDSTARS_g19.62) $(GDSTARS_g29.43) 0.02258 0.06773,$(eval SHEAR_OPTS_R$(R)_GD$(g) := --target-stderr 0.05)))
# - Fig. 3: the bed particles' vrms* (every run) and bed-fine restitution 0.2 to 1 at R = 5
#   and 7 at the high shear rates (0.8, the default, is the base variant).
# - The fine density over two decades, 250 to 25 000 kg/m^3, at R = 8.
VARIANTS := base e0.2 e0.4 e0.6 e1 rho250 rho25000
$(foreach e,0.2 0.4 0.6 1,$(eval SHEAR_OPTS_e$(e) := --restitution-bed-fine $(e))$(eval BEDS_e$(e) := base)$(eval RATIOS_e$(e) := 5 7)$(eval GDSTARS_e$(e) := 0.4 0.6 1 1.5)$(eval STATIC_e$(e) := no))
$(foreach r,250 25000,$(eval SHEAR_OPTS_rho$(r) := --fine-density $(r))$(eval BEDS_rho$(r) := base)$(eval RATIOS_rho$(r) := 8)$(eval GDSTARS_rho$(r) := 0.1 0.4 1)$(eval STATIC_rho$(r) := no))
# - Throats on the base beds at several gd* (fig1's THROATS_GDSTARS).
