# partsym workflow: every shape of a dataset through the pipeline, stage by stage.
# Default: `snakemake --cores 2 results/psb_chair.csv`; overlays: `--configfile config/X.yaml`.
from snakemake.utils import min_version, validate

min_version("8.0")


configfile: f"{workflow.basedir}/config/config.yaml"


validate(
    config, f"{workflow.basedir}/workflow/schemas/config.schema.yaml", set_default=True
)


include: "workflow/rules/common.smk"
include: "workflow/rules/data.smk"
include: "workflow/rules/sample.smk"
include: "workflow/rules/patches.smk"
include: "workflow/rules/icp.smk"
include: "workflow/rules/annotate.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/detect.smk"
include: "workflow/rules/bench.smk"


# Trivial steps run beside Snakemake, not as cluster jobs (profiles/slurm).
localrules:
    dataset,
    clouds_table,
    patches_table,
    icp_table,
    annotate_table,
    delta_sym,
    gt,
    pspsb,
    psb,
    psb_grown,
    report,
    untrained_model,


rule all:
    default_target: True
    input:
        f"{RUN_DIR}/report.md",
