# The fillet library (OpenVDB) is added by the hero-mesh work.
