# sensitivity: selected points at kappa/2 and 2 kappa (each its own equilibrated bed), and
# tracer against two-way coupling per R, which sets the default coupling of the other
# presets.
BEDS         := k75 k150 k300
EQ_OPTS_k75  := --kappa 75
EQ_OPTS_k150 := --kappa 150
EQ_OPTS_k300 := --kappa 300
PREPARE_OPTS := --seed 1
RATIOS       := 3 5 7 10
GDSTARS      := 0.03 0.1 0.4
VARIANTS     := tracer twoway
SHEAR_OPTS   := --passes 300 --max-time 100 --active-fines 8
SHEAR_OPTS_tracer := --coupling tracer
SHEAR_OPTS_twoway := --coupling two-way
THROATS_GDSTARS := 0.1
