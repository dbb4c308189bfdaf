# sensitivity: selected points under the layer profile control at half, once and twice its
# scheduled gain and under the per-particle drag at kappa = 15 and 150 (each its own
# equilibrated bed, all sheared at the P0 the gain-1 bed found at that gd*), and tracer
# against two-way coupling per R, which sets the default coupling of the other presets.
BEDS          := g05 g1 g2 drag15 drag150
EQ_OPTS_g05  := --control layer --control-gain 0.5
EQ_OPTS_g1    := --control layer --control-gain 1
EQ_OPTS_g2    := --control layer --control-gain 2
EQ_OPTS_drag15  := --control drag --kappa 15
EQ_OPTS_drag150 := --control drag --kappa 150
PREPARE_OPTS := --seed 1
RATIOS       := 3 5 7 10
GDSTARS      := 0.03 0.1 0.4 1
SHEAR_P0_BED := g1
VARIANTS     := tracer twoway
SHEAR_OPTS   := --passes 300 --max-time 100 --active-fines 8
SHEAR_OPTS_tracer := --coupling tracer
SHEAR_OPTS_twoway := --coupling two-way
THROATS_GDSTARS := 0.1
