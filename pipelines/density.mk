# density: fine density over two decades, 250 to 25 000 kg/m^3 (the published study finds
# v_rms changes by under 7 %).
PREPARE_OPTS := --seed 1
RATIOS       := 3 5 8
GDSTARS      := 0.1 0.4 1
VARIANTS     := rho250 rho2500 rho25000
SHEAR_OPTS   := --passes 500 --max-time 100 --active-fines 16
SHEAR_OPTS_rho250   := --fine-density 250
SHEAR_OPTS_rho2500  := --fine-density 2500
SHEAR_OPTS_rho25000 := --fine-density 25000
THROATS_GDSTARS := 0.1
