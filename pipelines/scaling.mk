# scaling: the d and g points of the published scaling figure, each its own bed: d in
# {2.5, 10, 15} mm at g = 9.81 and g in {4.91, 19.62, 29.43} m/s^2 at d = 5 mm, at the gd*
# of gamma_dot = 1, 10 and 100 1/s (the published study used 1 1/s for R <= 6 and 1-100 1/s
# for R = 7; here every R gets all three).
BEDS       := d2.5 d10 d15 g4.91 g19.62 g29.43
D_d2.5 := 0.0025
D_d10  := 0.010
D_d15  := 0.015
G_g4.91  := 4.91
G_g19.62 := 19.62
G_g29.43 := 29.43
gd_at = $(shell awk 'BEGIN { d = $(1); g = $(2); printf "%.4g %.4g %.4g", sqrt(d/g), 10*sqrt(d/g), 100*sqrt(d/g) }')
GDSTARS_d2.5   := $(call gd_at,0.0025,9.81)
GDSTARS_d10    := $(call gd_at,0.010,9.81)
GDSTARS_d15    := $(call gd_at,0.015,9.81)
GDSTARS_g4.91  := $(call gd_at,0.005,4.91)
GDSTARS_g19.62 := $(call gd_at,0.005,19.62)
GDSTARS_g29.43 := $(call gd_at,0.005,29.43)
PREPARE_OPTS := --seed 1
RATIOS       := 3 5 6 7
STATIC       := no
SHEAR_OPTS   := --passes 500 --max-time 100 --active-fines 16
THROATS_GDSTARS :=
