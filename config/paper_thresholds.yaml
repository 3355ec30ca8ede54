# The paper's fixed PSPSB thresholds (§4.1: delta_sym 0.025 for SymCL, 0.00025 for
# SymML) instead of the sweep on train+val; the other models are still swept.
# Stack after another config: --configfile config/paper.yaml config/paper_thresholds.yaml
bench:
  thresholds:
    symcl: 0.025
    symml: 0.00025
